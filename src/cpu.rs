//! The CPU reference engine: f64, Verlet half lists, per-slot pair forces gathered per
//! particle (no atomics, fixed summation order), so the result is the same bits with
//! any number of threads.
//!
//! One step (MODEL.md 7): half kick with the previous forces, drift, rebuild the list if
//! some particle moved half the skin, bond update and liquid counts (MODEL.md 4 a-c),
//! pair forces per slot, then per particle: wall forces, gather, gravity, half kick.

use crate::drum::{Drum, DrumPose, WallContact};
use crate::neighbor::{split_rows, NeighborList, SearchInput};
use crate::physics::{self, Viscous};
use crate::scene::{Liquid, Material};
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;


/// Everything the laws need, in SI units (see `docs/model.md`).
#[derive(Debug, Clone)]
pub struct Params {
    pub kn: f64,
    pub kt: f64,
    pub gamma_n: f64,
    pub gamma_t: f64,
    pub friction: f64,
    pub clamp_normal: bool,
    /// `2 pi gamma_s cos(theta)` (N/m)
    pub kappa: f64,
    /// contact angle (rad)
    pub theta: f64,
    /// Pa s
    pub viscosity: f64,
    /// asperity cut-off length `delta_0` (m)
    pub delta0: f64,
    pub lambda_c: f64,
    pub dt: f64,
    pub viscous: Viscous,
    pub gravity: DVec3,
}

impl Params {
    /// The laws' parameters for a material and liquid, smallest diameter `d_min` (m).
    pub fn new(m: &Material, l: &Liquid, d_min: f64, dt: f64, viscous: Viscous, gravity: DVec3) -> Params {
        Params {
            kn: m.kn,
            kt: m.kt,
            gamma_n: m.gamma_n,
            gamma_t: m.gamma_t,
            friction: m.friction,
            clamp_normal: m.clamp_normal,
            kappa: physics::capillary_kappa(l.surface_tension, l.contact_angle_deg.to_radians()),
            theta: l.contact_angle_deg.to_radians(),
            viscosity: l.viscosity,
            delta0: l.asperity * d_min,
            lambda_c: l.lambda_c,
            dt,
            viscous,
            gravity,
        }
    }
}

/// The particles, structure of arrays, in engine order (`id` maps to the user's order).
#[derive(Debug, Clone, Default)]
pub struct Particles {
    pub id: Vec<u32>,
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
    pub omega: Vec<DVec3>,
    pub radius: Vec<f64>,
    pub wet: Vec<bool>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
    pub fn push(&mut self, pos: DVec3, vel: DVec3, omega: DVec3, radius: f64, wet: bool) {
        self.id.push(self.pos.len() as u32);
        self.pos.push(pos);
        self.vel.push(vel);
        self.omega.push(omega);
        self.radius.push(radius);
        self.wet.push(wet);
    }
}

const CONTACT: u8 = 1;
const BOND: u8 = 2;
const WETPAIR: u8 = 4;

/// Per-pair state that must survive a list rebuild (spring, bond, bond liquid) and
/// per-pair constants cached at the build.
#[derive(Debug, Clone, Copy, Default)]
struct Slot {
    xi: DVec3,
    vb: f64,
    meff: f64,
    /// effective normal / tangential dashpots without lubrication (MODEL.md 6)
    gn: f64,
    gt: f64,
    flags: u8,
}

/// What a slot contributes: force on i (on j the opposite) and `n x Ft` (torque on a
/// member is its radius times this).
#[derive(Debug, Clone, Copy, Default)]
struct SlotOut {
    f: DVec3,
    tq: DVec3,
}

const WALL_SLOTS: usize = 4;

/// Tangential springs of a particle's wall contacts, keyed by wall id.
#[derive(Debug, Clone, Copy, Default)]
struct WallHistory {
    n: u8,
    wall: [u32; WALL_SLOTS],
    xi: [DVec3; WALL_SLOTS],
}

/// Why a run stopped as unstable: which particle, when, what.
#[derive(Debug, Clone, PartialEq)]
pub struct Instability {
    pub step: u64,
    pub time: f64,
    /// user-facing particle id
    pub particle: u32,
    pub reason: String,
}

impl std::fmt::Display for Instability {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "numerically unstable at step {} (t = {:.6e} s): particle {} {}",
            self.step, self.time, self.particle, self.reason
        )
    }
}

/// Energies (J) for the summary and the conservation tests.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Energy {
    pub kinetic: f64,
    pub rotational: f64,
    /// normal + tangential springs, pairs and walls
    pub elastic: f64,
    /// `-sum m g . r`
    pub gravitational: f64,
}

impl Energy {
    pub fn total(&self) -> f64 {
        self.kinetic + self.rotational + self.elastic + self.gravitational
    }
}

pub struct Engine {
    pub p: Particles,
    pub params: Params,
    pub drum: Option<Drum>,
    pub list: NeighborList,
    pub mass: Vec<f64>,
    inv_mass: Vec<f64>,
    inv_inertia: Vec<f64>,
    /// liquid per particle (m^3), 0 for dry
    pub liquid: Vec<f64>,
    wall_gn: Vec<f64>,
    wall_gt: Vec<f64>,
    slots: Vec<Slot>,
    out: Vec<SlotOut>,
    force: Vec<DVec3>,
    torque: Vec<DVec3>,
    /// bonds per particle after the last update (MODEL.md 4 b)
    pub nbonds: Vec<u32>,
    wall_hist: Vec<WallHistory>,
    pub time: f64,
    pub step: u64,
    skin: f64,
    any_wet: bool,
    /// bonds or springs that a rebuild could not carry over (must stay 0)
    pub lost_history: u64,
    /// `w` of MODEL.md 1: liquid volume / wet particle volume
    pub liquid_content: f64,
    /// wall-clock seconds spent in each phase of `step`
    pub timings: PhaseTimes,
    pair_table: PairTable,

}

/// Seconds spent per phase of the step, summed over steps.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct PhaseTimes {
    /// half kick + drift + stability checks
    pub drift: f64,
    /// displacement check and list rebuilds
    pub neighbor: f64,
    /// bond update and counts (wet scenes only)
    pub bonds: f64,
    /// pair forces
    pub pairs: f64,
    /// walls, gather, gravity, second half kick
    pub gather: f64,
}

/// Pair constants by size class: beds have a few sizes, so a rebuild copies them from a
/// table instead of evaluating two exponentials per listed pair. Scenes with many
/// distinct radii compute them per pair.
#[derive(Debug, Clone, Default)]
struct PairTable {
    class: Vec<u16>,
    nclass: usize,
    table: Vec<(f64, f64, f64)>,
}

impl PairTable {
    const MAX_CLASSES: usize = 64;

    fn new(e: &Engine) -> PairTable {
        let mut radii: Vec<u64> = e.p.radius.iter().map(|r| r.to_bits()).collect();
        radii.sort_unstable();
        radii.dedup();
        if radii.len() > Self::MAX_CLASSES {
            return PairTable::default();
        }
        let class: Vec<u16> = e.p.radius.iter().map(|r| radii.binary_search(&r.to_bits()).unwrap() as u16).collect();
        let first: Vec<usize> =
            (0..radii.len()).map(|c| class.iter().position(|&k| k as usize == c).unwrap()).collect();
        let nclass = radii.len();
        let mut table = Vec::with_capacity(nclass * nclass);
        for a in 0..nclass {
            for b in 0..nclass {
                table.push(e.pair_constants(first[a], first[b]));
            }
        }
        PairTable { class, nclass, table }
    }

    #[inline]
    fn get(&self, i: usize, j: usize, e: &Engine) -> (f64, f64, f64) {
        if self.nclass == 0 {
            e.pair_constants(i, j)
        } else {
            self.table[self.class[i] as usize * self.nclass + self.class[j] as usize]
        }
    }
}

/// Rows per parallel task: large enough to amortise scheduling, small enough to balance.
const ROWS_PER_TASK: usize = 256;

impl Engine {
    /// Build the engine; wet pairs in contact are bonded (MODEL.md 4, t = 0) and the
    /// forces of the initial state are computed.
    /// `density` in kg/m^3, `liquid_content` the `w` of MODEL.md 1, `skin` in m.
    pub fn new(
        p: Particles,
        params: Params,
        drum: Option<Drum>,
        density: f64,
        liquid_content: f64,
        skin: f64,
    ) -> Engine {
        let n = p.len();
        let mut e = Engine {
            mass: Vec::new(),
            inv_mass: Vec::new(),
            inv_inertia: Vec::new(),
            liquid: vec![0.0; n],
            wall_gn: Vec::new(),
            wall_gt: Vec::new(),
            slots: Vec::new(),
            out: Vec::new(),
            force: vec![DVec3::ZERO; n],
            torque: vec![DVec3::ZERO; n],
            nbonds: vec![0; n],
            wall_hist: vec![WallHistory::default(); n],
            time: 0.0,
            step: 0,
            skin,
            any_wet: false,
            lost_history: 0,
            liquid_content,
            timings: PhaseTimes::default(),
            pair_table: PairTable::default(),
            list: NeighborList::default(),
            params,
            drum,
            p,
        };
        e.set_density(density);
        e
    }

    /// Set the density (kg/m^3) of every particle and everything derived from masses.
    fn set_density(&mut self, density: f64) {
        let dt = self.params.dt;
        let v = self.params.viscous;
        self.mass = self.p.radius.iter().map(|&r| physics::sphere_mass(density, r)).collect();
        self.inv_mass = self.mass.iter().map(|m| 1.0 / m).collect();
        self.inv_inertia = self.mass.iter().zip(&self.p.radius).map(|(m, r)| 1.0 / (0.4 * m * r * r)).collect();
        self.wall_gn = self.mass.iter().map(|&m| physics::effective_damping(self.params.gamma_n, m, dt, v)).collect();
        self.wall_gt =
            self.mass.iter().map(|&m| physics::effective_damping(self.params.gamma_t, 2.0 / 7.0 * m, dt, v)).collect();
        self.pair_table = PairTable::new(self);
        self.refresh_wet();
    }

    /// Effective mass and dashpots of a pair, computed from the masses (MODEL.md 6).
    fn pair_constants(&self, i: usize, j: usize) -> (f64, f64, f64) {
        let prm = &self.params;
        let meff = physics::effective_mass(self.mass[i], self.mass[j]);
        (
            meff,
            physics::effective_damping(prm.gamma_n, meff, prm.dt, prm.viscous),
            physics::effective_damping(prm.gamma_t, 2.0 / 7.0 * meff, prm.dt, prm.viscous),
        )
    }

    /// Re-read the wet flags: liquid volumes, lists, initial bonds and forces.
    pub fn refresh_wet(&mut self) {
        let w = self.liquid_content;
        self.liquid = self
            .p
            .radius
            .iter()
            .zip(&self.p.wet)
            .map(|(&r, &wet)| if wet { w * physics::sphere_volume(r) } else { 0.0 })
            .collect();
        self.any_wet = self.p.wet.iter().filter(|&&w| w).count() >= 2;
        self.rebuild();
        // MODEL.md 4: at t = 0 (and when wet particles are assigned) every wet pair in
        // contact is bonded.
        self.update_bonds();
        self.compute_forces();
    }

    pub fn len(&self) -> usize {
        self.p.len()
    }

    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    /// Rebuild the Verlet list, carrying springs and bonds over.
    fn rebuild(&mut self) {
        let zero = vec![0.0; self.len()];
        let input = SearchInput {
            pos: &self.p.pos,
            radius: &self.p.radius,
            liquid: if self.any_wet { &self.liquid } else { &zero },
            reach_coef: 1.0 + 0.5 * self.params.theta,
        };
        let mut list = NeighborList::build(&input, self.skin);
        list.builds = self.list.builds + 1;
        let map = list.map_from(&self.list);
        let old = std::mem::take(&mut self.slots);
        let carried_history = old.iter().filter(|s| s.flags & (CONTACT | BOND) != 0).count();
        let wet = &self.p.wet;
        let table = &self.pair_table;
        let this = &*self;
        let slots: Vec<Slot> = (0..list.len())
            .into_par_iter()
            .with_min_len(1024)
            .map(|s| {
                let (i, j) = (list.owner[s] as usize, list.nbr[s] as usize);
                let (meff, gn, gt) = table.get(i, j, this);
                let mut slot = Slot { meff, gn, gt, flags: if wet[i] && wet[j] { WETPAIR } else { 0 }, ..Default::default() };
                let m = map[s];
                if m != u32::MAX {
                    let o = &old[m as usize];
                    slot.xi = o.xi;
                    slot.vb = o.vb;
                    slot.flags |= o.flags & (CONTACT | BOND);
                    if slot.flags & WETPAIR == 0 {
                        slot.flags &= !BOND;
                    }
                }
                slot
            })
            .collect();
        let kept = slots.iter().filter(|s| s.flags & (CONTACT | BOND) != 0).count();
        self.lost_history += carried_history.saturating_sub(kept) as u64;
        self.slots = slots;
        self.out = vec![SlotOut::default(); list.len()];
        self.list = list;
    }

    /// MODEL.md 4 (a)-(b): form bonds at contact, break them beyond the rupture distance
    /// of their previous liquid, then count bonds per particle.
    fn update_bonds(&mut self) {
        if !self.any_wet {
            return;
        }
        let theta = self.params.theta;
        let (pos, radius) = (&self.p.pos, &self.p.radius);
        let list = &self.list;
        let chunks = split_rows(&list.start, &mut self.slots, ROWS_PER_TASK);
        chunks.into_par_iter().for_each(|(rows, slots)| {
            let base = list.start[rows.start] as usize;
            for i in rows {
                for k in list.row(i) {
                    let s = &mut slots[k - base];
                    if s.flags & WETPAIR == 0 {
                        continue;
                    }
                    let j = list.nbr[k] as usize;
                    let delta = (pos[j] - pos[i]).length() - radius[i] - radius[j];
                    if s.flags & BOND != 0 {
                        // Newly formed bonds (vb = 0) are in contact: nothing to break.
                        if s.vb > 0.0 && delta > physics::rupture_distance(theta, s.vb) {
                            s.flags &= !BOND;
                            s.vb = 0.0;
                        }
                    } else if delta <= 0.0 {
                        s.flags |= BOND;
                        s.vb = 0.0;
                    }
                }
            }
        });
        let slots = &self.slots;
        self.nbonds.par_iter_mut().enumerate().with_min_len(ROWS_PER_TASK).for_each(|(i, nb)| {
            let mut c = 0;
            for k in list.row(i) {
                c += (slots[k].flags & BOND != 0) as u32;
            }
            for &k in list.reverse(i) {
                c += (slots[k as usize].flags & BOND != 0) as u32;
            }
            *nb = c;
        });
    }

    /// Pair forces into the per-slot outputs (MODEL.md 3-6), bond liquid (MODEL.md 4 c).
    fn pair_forces(&mut self) {
        let prm = &self.params;
        let (pos, vel, omega, radius) = (&self.p.pos, &self.p.vel, &self.p.omega, &self.p.radius);
        let (liquid, nbonds) = (&self.liquid, &self.nbonds);
        let list = &self.list;
        let cs = split_rows(&list.start, &mut self.slots, ROWS_PER_TASK);
        let co = split_rows(&list.start, &mut self.out, ROWS_PER_TASK);
        cs.into_par_iter().zip(co).for_each(|((rows, slots), (_, outs))| {
            let base = list.start[rows.start] as usize;
            for i in rows {
                let (ri, rad_i) = (pos[i], radius[i]);
                for k in list.row(i) {
                    let j = list.nbr[k] as usize;
                    let s = &mut slots[k - base];
                    let o = &mut outs[k - base];
                    let rsum = rad_i + radius[j];
                    let bonded = s.flags & BOND != 0;
                    let d2 = (pos[j] - ri).length_squared();
                    if d2 >= rsum * rsum && !bonded {
                        // Apart and unbonded: the spring is deleted (MODEL.md 3).
                        s.flags &= !CONTACT;
                        s.xi = DVec3::ZERO;
                        *o = SlotOut::default();
                        continue;
                    }
                    let kin =
                        physics::pair_kinematics(ri, pos[j], vel[i], vel[j], omega[i], omega[j], rad_i, radius[j]);
                    let mut f_normal = 0.0;
                    let mut ft = DVec3::ZERO;
                    let mut c_lub_eff = 0.0;
                    let c_lub = if bonded && prm.viscosity > 0.0 {
                        physics::lubrication_coefficient(
                            (rad_i * radius[j]).sqrt(),
                            prm.viscosity,
                            kin.delta,
                            prm.delta0,
                        )
                    } else {
                        0.0
                    };
                    if kin.delta < 0.0 {
                        // Dashpot and lubrication act together on the same relative speed,
                        // so the exponential treatment applies to their sum (MODEL.md 6).
                        let gn = if c_lub > 0.0 && prm.viscous == Viscous::Exponential {
                            let c = prm.gamma_n + c_lub;
                            let ce = physics::effective_damping(c, s.meff, prm.dt, prm.viscous);
                            c_lub_eff = ce * c_lub / c;
                            ce * prm.gamma_n / c
                        } else {
                            c_lub_eff = c_lub;
                            s.gn
                        };
                        let fnc = physics::normal_contact_force(prm.kn, gn, kin.delta, kin.vn, prm.clamp_normal);
                        let (f, xi) =
                            physics::tangential_force(s.xi, kin.ut, kin.n, prm.dt, prm.kt, s.gt, prm.friction, fnc);
                        ft = f;
                        s.xi = xi;
                        s.flags |= CONTACT;
                        f_normal += fnc;
                    } else {
                        s.flags &= !CONTACT;
                        s.xi = DVec3::ZERO;
                        if c_lub > 0.0 {
                            c_lub_eff = physics::effective_damping(c_lub, s.meff, prm.dt, prm.viscous);
                        }
                    }
                    if bonded {
                        let vb = physics::bond_volume(liquid[i], nbonds[i], liquid[j], nbonds[j]);
                        s.vb = vb;
                        let pr = physics::pair_radii(rad_i, radius[j]);
                        let d_rupt = physics::rupture_distance(prm.theta, vb);
                        let lambda = physics::capillary_lambda(prm.lambda_c, pr.ratio, vb, pr.rh);
                        f_normal += physics::capillary_force(prm.kappa, pr.rg, kin.delta, lambda, d_rupt);
                        f_normal += c_lub_eff * kin.vn;
                    }
                    o.f = -f_normal * kin.n + ft;
                    o.tq = kin.n.cross(ft);
                }
            }
        });
    }

    /// Per particle: walls, gather of pair forces, gravity. With `kick`, also the second
    /// half kick of velocity Verlet.
    fn gather(&mut self, kick: bool) {
        let prm = &self.params;
        let half = 0.5 * prm.dt;
        let drum = self.drum.as_ref();
        let pose = drum.map(|d| d.pose(d.phase(self.time)));
        let pose = pose.as_ref();

        let list = &self.list;
        let out = &self.out;
        let (pos, radius) = (&self.p.pos, &self.p.radius);
        let (mass, inv_mass, inv_inertia) = (&self.mass, &self.inv_mass, &self.inv_inertia);
        let (wall_gn, wall_gt) = (&self.wall_gn, &self.wall_gt);
        (
            self.p.vel.par_iter_mut(),
            self.p.omega.par_iter_mut(),
            self.force.par_iter_mut(),
            self.torque.par_iter_mut(),
            self.wall_hist.par_iter_mut(),
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(ROWS_PER_TASK)
            .for_each(|(i, (v, w, f_out, t_out, hist))| {
                let mut f = mass[i] * prm.gravity;
                let mut tq = DVec3::ZERO;
                for k in list.row(i) {
                    f += out[k].f;
                    tq += out[k].tq;
                }
                for &k in list.reverse(i) {
                    f -= out[k as usize].f;
                    tq += out[k as usize].tq;
                }
                let mut t = radius[i] * tq;
                if let Some(d) = drum {
                    let (wf, wt) = wall_forces(d, pose.unwrap(), prm, pos[i], *v, *w, radius[i], wall_gn[i], wall_gt[i], hist);
                    f += wf;
                    t += wt;
                }
                *f_out = f;
                *t_out = t;
                if kick {
                    *v += half * inv_mass[i] * f;
                    *w += half * inv_inertia[i] * t;
                }
            });
    }

    fn compute_forces(&mut self) {
        self.pair_forces();
        self.gather(false);
    }

    /// One velocity-Verlet step. On an instability the state is left as it was found
    /// after the drift, for the caller to write out.
    pub fn step(&mut self) -> Result<(), Instability> {
        let dt = self.params.dt;
        let half = 0.5 * dt;
        let t0 = Instant::now();
        // Half kick with the previous forces, then drift.
        let (inv_mass, inv_inertia) = (&self.inv_mass, &self.inv_inertia);
        let (force, torque, radius) = (&self.force, &self.torque, &self.p.radius);
        let drum = self.drum.as_ref();
        let ref_pos = &self.list.ref_pos;
        let (bad, moved2) = (self.p.pos.par_iter_mut(), self.p.vel.par_iter_mut(), self.p.omega.par_iter_mut())
            .into_par_iter()
            .enumerate()
            .with_min_len(ROWS_PER_TASK)
            .map(|(i, (r, v, w))| {
                *v += half * inv_mass[i] * force[i];
                *w += half * inv_inertia[i] * torque[i];
                let dr = dt * *v;
                *r += dr;
                let code = if !(r.is_finite() && w.is_finite()) {
                    1
                } else if dr.length_squared() > radius[i] * radius[i] {
                    2
                } else if drum.is_some_and(|d| d.escaped(*r)) {
                    3
                } else {
                    0
                };
                let moved2 = (*r - ref_pos[i]).length_squared();
                (if code == 0 { u64::MAX } else { ((i as u64) << 2) | code }, moved2)
            })
            .reduce(|| (u64::MAX, 0.0), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        self.step += 1;
        self.time = self.step as f64 * dt;
        if bad != u64::MAX {
            let i = (bad >> 2) as usize;
            let reason = match bad & 3 {
                1 => "has a non-finite position or spin (NaN or infinity)".to_string(),
                2 => format!(
                    "moved more than its radius ({:.3e} m) in one step (speed {:.3e} m/s)",
                    radius[i],
                    self.p.vel[i].length()
                ),
                _ => format!("left the drum (centre at {:?} m)", self.p.pos[i].to_array()),
            };
            return Err(Instability { step: self.step, time: self.time, particle: self.p.id[i], reason });
        }
        let t1 = Instant::now();
        let half_skin = 0.5 * self.skin;
        if moved2 > half_skin * half_skin {

            self.rebuild();
        }
        let t2 = Instant::now();
        self.update_bonds();
        let t3 = Instant::now();
        self.pair_forces();
        let t4 = Instant::now();
        self.gather(true);
        let t5 = Instant::now();
        let tm = &mut self.timings;
        tm.drift += (t1 - t0).as_secs_f64();
        tm.neighbor += (t2 - t1).as_secs_f64();
        tm.bonds += (t3 - t2).as_secs_f64();
        tm.pairs += (t4 - t3).as_secs_f64();
        tm.gather += (t5 - t4).as_secs_f64();
        Ok(())
    }

    /// Run `n` steps, stopping at the first instability.
    pub fn run(&mut self, n: u64) -> Result<(), Instability> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// Bonds as pairs of engine indices (i < j), in list order.
    pub fn bonds(&self) -> Vec<(u32, u32)> {
        self.slots
            .iter()
            .enumerate()
            .filter(|(_, s)| s.flags & BOND != 0)
            .map(|(k, _)| (self.list.owner[k], self.list.nbr[k]))
            .collect()
    }

    /// Each bond (engine indices, i < j) with the liquid `V_b` of its last force pass.
    pub fn bond_volumes(&self) -> Vec<((u32, u32), f64)> {
        self.slots
            .iter()
            .enumerate()
            .filter(|(_, s)| s.flags & BOND != 0)
            .map(|(k, s)| ((self.list.owner[k], self.list.nbr[k]), s.vb))
            .collect()
    }

    /// Liquid in bonds (their current `V_b`) plus films of unbonded wet particles (m^3).
    /// Equals `sum L_i` up to round-off (MODEL.md 4).
    pub fn liquid_in_bonds_and_films(&self) -> f64 {
        let bonds: f64 = self
            .slots
            .iter()
            .enumerate()
            .filter(|(_, s)| s.flags & BOND != 0)
            .map(|(k, _)| {
                let (i, j) = (self.list.owner[k] as usize, self.list.nbr[k] as usize);
                physics::bond_volume(self.liquid[i], self.nbonds[i], self.liquid[j], self.nbonds[j])
            })
            .sum();
        let films: f64 = (0..self.len()).filter(|&i| self.nbonds[i] == 0).map(|i| self.liquid[i]).sum();
        bonds + films
    }

    /// Total liquid `sum L_i` (m^3).
    pub fn liquid_total(&self) -> f64 {
        self.liquid.iter().sum()
    }

    pub fn momentum(&self) -> DVec3 {
        self.p.vel.iter().zip(&self.mass).map(|(v, m)| *m * *v).sum()
    }

    /// Kinetic, rotational, elastic (springs) and gravitational energy.
    pub fn energy(&self) -> Energy {
        let prm = &self.params;
        let mut e = Energy::default();
        for i in 0..self.len() {
            e.kinetic += 0.5 * self.mass[i] * self.p.vel[i].length_squared();
            e.rotational += 0.5 / self.inv_inertia[i] * self.p.omega[i].length_squared();
            e.gravitational -= self.mass[i] * prm.gravity.dot(self.p.pos[i]);
        }
        for (k, s) in self.slots.iter().enumerate() {
            let (i, j) = (self.list.owner[k] as usize, self.list.nbr[k] as usize);
            let delta = (self.p.pos[j] - self.p.pos[i]).length() - self.p.radius[i] - self.p.radius[j];
            if delta < 0.0 {
                e.elastic += 0.5 * prm.kn * delta * delta + 0.5 * prm.kt * s.xi.length_squared();
            }
        }
        if let Some(d) = &self.drum {
            let pose = d.pose(d.phase(self.time));
            let mut c = [WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
            for i in 0..self.len() {
                let m = d.contacts(self.p.pos[i], self.p.radius[i], &pose, &mut c);
                for w in &c[..m] {
                    e.elastic += 0.5 * prm.kn * w.delta * w.delta;
                }
                let h = &self.wall_hist[i];
                for xi in &h.xi[..h.n as usize] {
                    e.elastic += 0.5 * prm.kt * xi.length_squared();
                }
            }
        }
        e
    }

    /// Number of slots in the neighbour list.
    pub fn list_len(&self) -> usize {
        self.list.len()
    }

    /// Number of contacts (pairs with overlap at the last force pass).
    pub fn contacts(&self) -> usize {
        self.slots.iter().filter(|s| s.flags & CONTACT != 0).count()
    }
}

/// MODEL.md 8: the contact laws of section 3 against every wall the sphere overlaps,
/// with the wall's velocity `Omega x r` at the contact point and `m_eff = m_i`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn wall_forces(
    d: &Drum,
    pose: &DrumPose,
    prm: &Params,
    r: DVec3,
    v: DVec3,
    w: DVec3,
    radius: f64,
    gn: f64,
    gt: f64,
    hist: &mut WallHistory,
) -> (DVec3, DVec3) {
    let mut c = [WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
    let m = d.contacts(r, radius, pose, &mut c);
    if m == 0 {
        // The common case: no wall, nothing to remember (and no 100-byte copy).
        hist.n = 0;
        return (DVec3::ZERO, DVec3::ZERO);
    }
    let mut f = DVec3::ZERO;

    let mut t = DVec3::ZERO;
    let mut next = WallHistory::default();
    for wc in &c[..m.min(WALL_SLOTS)] {
        let lever = radius * wc.n;
        let u = (v + w.cross(lever)) - d.wall_velocity(r + lever);
        let vn = u.dot(wc.n);
        let ut = u - vn * wc.n;
        let fnc = physics::normal_contact_force(prm.kn, gn, wc.delta, vn, prm.clamp_normal);
        let old = (0..hist.n as usize).find(|&q| hist.wall[q] == wc.wall).map(|q| hist.xi[q]).unwrap_or(DVec3::ZERO);
        let (ft, xi) = physics::tangential_force(old, ut, wc.n, prm.dt, prm.kt, gt, prm.friction, fnc);
        let q = next.n as usize;
        next.wall[q] = wc.wall;
        next.xi[q] = xi;
        next.n += 1;
        f += -fnc * wc.n + ft;
        t += lever.cross(ft);
    }
    *hist = next;
    (f, t)
}
