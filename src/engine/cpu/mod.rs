//! The CPU reference engine: f64, Verlet half lists, per-slot pair forces gathered per
//! particle (no atomics, fixed summation order), so the result is the same bits with
//! any number of threads.
//!
//! One step (docs/model.md 7), its phases named as the GPU's (docs/gpu.md): `kick_drift`
//! (half kick with the previous forces, drift, stability checks), the list rebuild if
//! the two largest displacements sum past the skin or a re-sort is due (`lists.rs`),
//! `bond_update` and `bond_count` (docs/model.md 4 a-c; after the first step of a run
//! and between rebuilds only the ends of changed bonds are recounted), `pair_forces`
//! (the scan of the listed pairs for those in contact or bonded, then the combined pair
//! law for them, each row's sum), `gather` (per particle: its weight,
//! the pairs' reverse sides, walls, half kick); in `phases.rs`.
//!
//! `run` (`step.rs`) executes them on a fixed team of threads (`team.rs`), each owning
//! one range, with a barrier wherever a phase reads what another thread's range wrote:
//! `kick_drift | rebuild? | bond_update | bond_count | pair_forces | gather` (the bond
//! phases only with wet particles; gather to the next kick_drift needs none, as both
//! touch only own particles). This file holds the engine's state and its read-outs.

mod damping;
mod lists;
pub mod neighbor;
mod phases;
mod step;
pub mod team;
pub mod wetting;

use crate::engine::cpu::neighbor::NeighborList;
use crate::engine::cpu::team::{balanced_bounds, Raw};
use crate::engine::EngineConfig;
use crate::model::drum::{Drum, WallContact};
use crate::model::laws::{self, Bridge, LawParams, PairConstants};
use crate::model::mesh::NearCache;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// The particles, structure of arrays, in engine order (`id` maps to the user's order).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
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
const OUT_ZERO: u8 = 8;

/// Per-pair state that must survive a list rebuild (spring, bond, bond liquid) and
/// per-pair constants cached at the build.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
struct Slot {
    xi: DVec3,
    vb: f64,
    /// the pair's constants from the size-class table (`rg` is read for bonds only)
    c: PairConstants,
    /// the bridge of the bond's `vb` (recomputed only when `vb` changes: a cube root
    /// and a root saved per bond and step)
    bridge: Bridge,
    /// the rolling torque of the contact (a rolling law's history; a checkpoint keeps
    /// it apart, `EngineState::rolling`, so that format-4 checkpoints still read)
    #[serde(skip)]
    roll: DVec3,
}

/// What a slot contributes: force on i (on j the opposite) and `n x Ft` (torque on a
/// member is its radius times this).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
struct SlotOut {
    f: DVec3,
    tq: DVec3,
}

const WALL_SLOTS: usize = 4;

/// Tangential springs (and rolling torques) of a particle's wall contacts, keyed by wall id.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
struct WallHistory {
    n: u8,
    wall: [u32; WALL_SLOTS],
    xi: [DVec3; WALL_SLOTS],
    /// kept apart by a checkpoint, as `Slot::roll`
    #[serde(skip)]
    roll: [DVec3; WALL_SLOTS],
}

/// A wall contact of the force pass as the split damping update reads it: its normal
/// (from the particle to the wall) and gap.
type WallGeometry = [(DVec3, f64); WALL_SLOTS];

/// What the split damping update (docs/model.md 6) did, for the stress tool's ledger:
/// kinetic energy removed (J, translational + rotational, in the drum's turning frame),
/// summed over the steps since `set_ledger`, and the least removed in one step (a step
/// that added energy would make it negative); bridges formed and ruptured.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct DampingLedger {
    pub steps: u64,
    pub removed: f64,
    pub least_in_a_step: f64,
    pub steps_adding_energy: u64,
    pub bridges_formed: u64,
    pub bridges_ruptured: u64,
}

/// Why a run stopped as unstable: which particle, when, what.
#[derive(Debug, Clone, PartialEq, Serialize)]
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

/// Seconds spent per phase of the step, summed over steps.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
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
    /// the split treatment's damping update (docs/model.md 6)
    pub damping: f64,
}

/// Pair constants by size class: beds have a few sizes, so a rebuild copies them from a
/// table instead of evaluating two exponentials and a root per listed pair. Scenes with many
/// distinct radii compute them per pair.
#[derive(Debug, Clone, Default)]
struct PairTable {
    class: Vec<u16>,
    nclass: usize,
    table: Vec<PairConstants>,
}

impl PairTable {
    const MAX_CLASSES: usize = 64;

    fn new(e: &CpuEngine) -> PairTable {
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
    fn get(&self, i: usize, j: usize, e: &CpuEngine) -> PairConstants {
        if self.nclass == 0 {
            e.pair_constants(i, j)
        } else {
            self.table[self.class[i] as usize * self.nclass + self.class[j] as usize]
        }
    }
}

/// Everything of an engine's state that the next step reads and the scene does not fix:
/// a checkpoint (`checkpoint.rs`) holds this, and `CpuEngine::restore` continues from it
/// bit for bit. The laws' parameters and the drum come from the scene again.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EngineState {
    p: Particles,
    list: NeighborList,
    mass: Vec<f64>,
    inv_mass: Vec<f64>,
    inv_inertia: Vec<f64>,
    liquid: Vec<f64>,
    wall_gn: Vec<f64>,
    wall_gt: Vec<f64>,
    slots: Vec<Slot>,
    flags: Vec<u8>,
    out: Vec<SlotOut>,
    force: Vec<DVec3>,
    torque: Vec<DVec3>,
    nbonds: Vec<u32>,
    wall_hist: Vec<WallHistory>,
    time: f64,
    step: u64,
    any_wet: bool,
    lost_history: u64,
    timings: PhaseTimes,
    /// a rolling law's history, per slot and per particle's wall contacts: not in the
    /// postcard body (whose layout is format 4's), but in the checkpoint's section after it
    /// (`checkpoint::save`); empty without a rolling law
    #[serde(skip)]
    pub rolling: Vec<DVec3>,
    #[serde(skip)]
    pub wall_rolling: Vec<[DVec3; WALL_SLOTS]>,
}

pub struct CpuEngine {
    pub p: Particles,
    pub params: LawParams,
    pub drum: Option<Drum>,
    pub list: NeighborList,
    pub mass: Vec<f64>,
    inv_mass: Vec<f64>,
    inv_inertia: Vec<f64>,
    /// liquid per particle (m^3), 0 for dry
    pub liquid: Vec<f64>,
    /// each particle's constants against a wall (`laws::wall_constants`)
    wall_c: Vec<PairConstants>,
    slots: Vec<Slot>,
    /// per slot: CONTACT, BOND, WETPAIR, OUT_ZERO. Apart from the slots, so that the
    /// many listed pairs that are apart cost a byte a pass, not a slot's cache line
    flags: Vec<u8>,
    out: Vec<SlotOut>,
    force: Vec<DVec3>,
    torque: Vec<DVec3>,
    /// bonds per particle after the last update (docs/model.md 4 b)
    pub nbonds: Vec<u32>,
    /// each particle's share of its liquid per bond, `L_i / n_i` (`laws::liquid_share`),
    /// kept with `nbonds` so that a bond's `V_b` costs an addition, not two divisions
    share: Vec<f64>,
    /// the slot arrays of the list before the current one, reused by the next build
    /// (written whole by `carry_rows`, so never cleared)
    spare: (Vec<Slot>, Vec<u8>),
    wall_hist: Vec<WallHistory>,
    /// each particle's kept triangles of a drum mesh, none without one (derived: not in a
    /// checkpoint, and the results do not depend on it)
    wall_near: Vec<NearCache>,
    pub time: f64,
    pub step: u64,
    /// density, liquid content, skin, threads, re-sort interval
    config: EngineConfig,
    any_wet: bool,
    /// bonds or springs that a rebuild could not carry over (must stay 0)
    pub lost_history: u64,
    /// wall-clock seconds spent in each phase of `step`
    pub timings: PhaseTimes,
    pair_table: PairTable,
    /// team partition: thread t owns particles `bounds[t]..bounds[t+1]`
    bounds: Vec<usize>,
    /// whether the gather reads only the slots the pair law ran for (few pairs in
    /// contact), or every reverse slot; set at each build, no effect on the bits
    gather_by_hits: bool,
    /// `gather_by_hits` fixed by a test (`set_gather_by_hits`), else chosen per build
    gather_override: Option<bool>,
    /// the dry contacts' lanes in AVX registers (where the processor has them, unless
    /// `set_avx` said not); no effect on the bits
    avx: bool,
    /// the split damping update's scratch of a step, not state between steps (`Damping`)
    damping: Damping,
    /// the split damping update's ledger and the bridge counts, when `set_ledger` asked
    pub ledger: Option<DampingLedger>,
    /// under a rolling law: each slot's rolling torque of this step's force pass (on the
    /// owner `-M`, on the other `+M`) and each particle's sum of them (scratch of a step)
    roll_out: Vec<DVec3>,
    roll_sum: Vec<DVec3>,
}

/// The split damping update's per-particle scratch (docs/model.md 6, split): each
/// particle's damped pairs and walls (`n_i` of `laws::split_mass`), the sums of its row's
/// impulses, its wall contacts of the force pass, and (with a ledger) the kinetic energy
/// the update took from it this step. Sized at each build; written and read within a step.
#[derive(Debug, Clone, Default)]
struct Damping {
    count: Vec<u32>,
    row_f: Vec<DVec3>,
    row_t: Vec<DVec3>,
    walls: Vec<WallGeometry>,
    removed: Vec<f64>,
    /// per slot: the decays of its last update and what they were computed from, kept
    /// while the list is (`Decay`); per particle, those of its walls
    decays: Vec<Decay>,
    wall_decays: Vec<Decay>,
    /// per slot: the pair's unit normal and gap of this step's force pass
    /// (`laws::pair_geometry`), for the sweeps (written for every slot the law ran for)
    geometry: Vec<(DVec3, f64)>,
    /// whether the contacts and the bonds are damped at all (a pair counts in `n_i` only
    /// where its update can do something)
    contacts: bool,
    bonds: bool,
}

/// A slot's `laws::damping_factors` and their arguments (the split mass, the summed
/// coefficient, contact): the two `expm1` of a damped pair are the same in every sweep of
/// a step (positions do not change between sweeps) and from step to step while its
/// members' damped pairs and its gap's lubrication do, which in a resting bed is most
/// steps. The same bits as computing them afresh. `m` NaN: nothing kept.
#[derive(Debug, Clone, Copy)]
struct Decay {
    m: f64,
    c: f64,
    contact: bool,
    en: f64,
    et: f64,
}

impl Default for Decay {
    fn default() -> Decay {
        Decay { m: f64::NAN, c: 0.0, contact: false, en: 0.0, et: 0.0 }
    }
}

impl Decay {
    /// `laws::damping_factors` of these arguments: the kept ones where they are the same,
    /// else computed and kept.
    #[inline(always)]
    fn of(&mut self, dt: f64, m: f64, c: laws::DampingCoefficients, contact: bool) -> (f64, f64) {
        // The tangential dashpot is a function of the gap as the total is (constant, or
        // Mindlin's growing with the overlap as the restitution's normal one does).
        if !(self.m == m && self.c == c.total && self.contact == contact) {
            let (en, et) = laws::damping_factors(dt, m, c, contact);
            *self = Decay { m, c: c.total, contact, en, et };
        }
        (self.en, self.et)
    }
}

/// A team thread's slots that the pair law ran for this step (`pair_forces` fills its
/// own, `gather` reads everyone's).
type Hits = std::sync::RwLock<Vec<u32>>;

/// The flags that are history (carried over a rebuild).
const CONTACT_FLAGS: u8 = CONTACT | BOND;

/// Raw handles on everything the phases touch, published to the team after each
/// (re)build. Protocol: between two barriers an array is either only read, or written
/// in disjoint per-thread ranges and not read by others.
#[derive(Clone, Copy)]
struct View {
    pos: Raw<DVec3>,
    vel: Raw<DVec3>,
    omega: Raw<DVec3>,
    force: Raw<DVec3>,
    torque: Raw<DVec3>,
    slots: Raw<Slot>,
    flags: Raw<u8>,
    out: Raw<SlotOut>,
    nbonds: Raw<u32>,
    share: Raw<f64>,
    wall_hist: Raw<WallHistory>,
    wall_near: Raw<NearCache>,
    damp_count: Raw<u32>,
    damp_f: Raw<DVec3>,
    damp_t: Raw<DVec3>,
    damp_walls: Raw<WallGeometry>,
    damp_removed: Raw<f64>,
    damp_decays: Raw<Decay>,
    damp_wall_decays: Raw<Decay>,
    damp_geometry: Raw<(DVec3, f64)>,
    roll_out: Raw<DVec3>,
    roll_sum: Raw<DVec3>,
}

/// What a drift reports: the first unstable particle (index << 2 | reason, or MAX) and
/// the two largest squared displacements since the list build.
type DriftReport = (u64, Moved);

/// The two largest squared displacements since the list build (`first >= second`): a
/// pair can have come within contact range only if its two ends moved more than the
/// skin together, so the list holds while `|d1| + |d2| <= skin` (one fast particle
/// alone no longer rebuilds everyone's list, as `2 |d1| > skin` did). When the lists
/// are rebuilt does not change results (`reorder_due`).
#[derive(Clone, Copy, Default, Debug)]
pub(super) struct Moved {
    pub first: f64,
    pub second: f64,
}

impl Moved {
    #[inline(always)]
    pub fn add(&mut self, d2: f64) {
        if d2 > self.second {
            if d2 > self.first {
                self.second = self.first;
                self.first = d2;
            } else {
                self.second = d2;
            }
        }
    }

    /// Whether some pair may have come within contact range unlisted.
    pub fn exceeds(&self, skin: f64) -> bool {
        self.first.sqrt() + self.second.sqrt() > skin
    }
}

/// `CpuEngine::particle_constants`: mass, inverse mass, inverse moment of inertia and the
/// constants against a wall, per particle.
pub type ParticleConstants<'a> = (&'a [f64], &'a [f64], &'a [f64], &'a [PairConstants]);

impl CpuEngine {
    /// Build the engine; wet pairs in contact are bonded (docs/model.md 4, t = 0) and the
    /// forces of the initial state are computed.
    pub fn new(p: Particles, params: LawParams, drum: Option<Drum>, config: &EngineConfig) -> CpuEngine {
        let n = p.len();
        let mut e = CpuEngine {
            mass: Vec::new(),
            inv_mass: Vec::new(),
            inv_inertia: Vec::new(),
            liquid: vec![0.0; n],
            wall_c: Vec::new(),
            slots: Vec::new(),
            flags: Vec::new(),
            out: Vec::new(),
            force: vec![DVec3::ZERO; n],
            torque: vec![DVec3::ZERO; n],
            nbonds: vec![0; n],
            share: vec![0.0; n],
            spare: (Vec::new(), Vec::new()),
            wall_hist: vec![WallHistory::default(); n],
            wall_near: vec![NearCache::default(); if drum.as_ref().is_some_and(|d| d.mesh.is_some()) { n } else { 0 }],
            time: 0.0,
            step: 0,
            config: config.clone(),
            any_wet: false,
            lost_history: 0,
            timings: PhaseTimes::default(),
            pair_table: PairTable::default(),
            bounds: vec![0, n],
            gather_by_hits: false,
            gather_override: None,
            avx: crate::model::lanes::avx_detected(),
            damping: Damping::default(),
            ledger: None,
            roll_out: Vec::new(),
            roll_sum: Vec::new(),
            list: NeighborList::default(),
            params,
            drum,
            p,
        };
        e.set_density(config.density);
        e
    }

    /// Set the density (kg/m^3) of every particle and everything derived from masses.
    fn set_density(&mut self, density: f64) {
        self.mass = self.p.radius.iter().map(|&r| laws::sphere_mass(density, r)).collect();
        self.inv_mass = self.mass.iter().map(|m| 1.0 / m).collect();
        self.inv_inertia = self.mass.iter().zip(&self.p.radius).map(|(m, r)| 1.0 / (0.4 * m * r * r)).collect();
        self.set_dashpots();
        self.refresh_wet();
    }

    /// The dashpots the force pass applies (docs/model.md 6, per the viscous treatment):
    /// the walls' per particle and the pairs' by size class.
    fn set_dashpots(&mut self) {
        self.set_wall_constants();
        self.pair_table = PairTable::new(self);
    }

    /// `wall_c` from the masses and radii.
    fn set_wall_constants(&mut self) {
        let prm = &self.params;
        self.wall_c = self.mass.iter().zip(&self.p.radius).map(|(&m, &r)| laws::wall_constants(prm, m, r)).collect();
    }

    /// Step under another viscous treatment from the next step on (the list is rebuilt so
    /// that every pair's dashpots are the new treatment's; history kept): for the bench,
    /// which times both on one settled bed. The next half kick still uses the forces the
    /// last step computed.
    pub fn set_viscous(&mut self, viscous: laws::Viscous) {
        self.set_numerics(self.params.dt, viscous);
    }

    /// `set_viscous` with a time step too (s): the bench times one settled bed at the dts
    /// and treatments it compares. The time keeps its value (steps count from it).
    pub fn set_numerics(&mut self, dt: f64, viscous: laws::Viscous) {
        (self.params.dt, self.params.viscous) = (dt, viscous);
        self.set_dashpots();
        self.rebuild_serial();
    }

    /// The constants of pair (i, j) from the sub-models (`laws::pair_constants`).
    fn pair_constants(&self, i: usize, j: usize) -> PairConstants {
        laws::pair_constants(&self.params, (self.mass[i], self.mass[j]), (self.p.radius[i], self.p.radius[j]))
    }

    /// Re-read the wet flags: liquid volumes, lists, initial bonds and forces.
    pub fn refresh_wet(&mut self) {
        let w = self.config.liquid_content;
        self.liquid = self
            .p
            .radius
            .iter()
            .zip(&self.p.wet)
            .map(|(&r, &wet)| if wet { w * laws::sphere_volume(r) } else { 0.0 })
            .collect();
        self.any_wet = self.p.wet.iter().filter(|&&w| w).count() >= 2;
        self.rebuild_serial();
        // docs/model.md 4: at t = 0 (and when wet particles are assigned) every wet pair in
        // contact is bonded.
        let n = self.len();
        let v = self.view();
        if self.any_wet {
            unsafe {
                self.bond_update(v, 0..n, &mut Vec::new());
                self.bond_count(v, 0..n);
            }
        }
        self.recompute_forces();
    }

    /// The bridges of a freshly wetted bed (docs/model.md, "Bonds at wetting", a choice):
    /// besides the wet pairs in contact, every wet pair whose gap is within the rupture
    /// distance of the bridge it would hold (`wetting::wetting_bonds`). Returns the number of
    /// bonds. Call after `refresh_wet` (the wet flags and liquids are set).
    pub fn bond_wetted(&mut self) -> usize {
        let pairs = self.wetting_pairs();
        self.insert_bonds(&pairs);
        let n = self.len();
        let v = self.view();
        unsafe { self.bond_count(v, 0..n) };
        self.recompute_forces();
        pairs.len()
    }

    /// The consistent bond set of `bond_wetted`, as (i, j) with i < j, engine indices.
    fn wetting_pairs(&self) -> Vec<(u32, u32)> {
        if !self.any_wet {
            return Vec::new();
        }
        let wet: Vec<u32> = (0..self.len() as u32).filter(|&i| self.p.wet[i as usize]).collect();
        wetting::wetting_bonds(&self.p.pos, &self.p.radius, &self.liquid, &wet, self.params.theta)
    }

    /// Add `pairs` (i < j) to the current list as bonds; the list is the same build grown
    /// by the pairs farther apart than its cutoff, which later rebuilds keep as bonds.
    fn insert_bonds(&mut self, pairs: &[(u32, u32)]) {
        let n = self.len();
        let mut rows: Vec<Vec<u32>> = (0..n).map(|i| self.list.row(i).map(|k| self.list.nbr[k]).collect()).collect();
        for &(i, j) in pairs {
            if let Err(at) = rows[i as usize].binary_search(&j) {
                rows[i as usize].insert(at, j);
            }
        }
        let lens: Vec<u32> = rows.iter().map(|r| r.len() as u32).collect();
        let flat: Vec<u32> = rows.concat();
        let builds = self.list.builds;
        self.install_list(NeighborList::assemble(&lens, &[&flat], &self.list.ref_pos));
        self.list.builds = builds;
        for &(i, j) in pairs {
            let k = self.list.row(i as usize).find(|&k| self.list.nbr[k] == j).expect("inserted");
            self.flags[k] |= BOND;
        }
    }

    /// The forces of the current state again (the pair pass, springs advanced as in a
    /// step, and the gather with the walls), keeping the list and the bonds: for tests
    /// that hold the GPU engine's forces of the same state to these.
    /// `refresh_wet` ends with it.
    pub fn recompute_forces(&mut self) {
        let n = self.len();
        let v = self.view();
        unsafe {
            let mut hits = Vec::new();
            self.pair_forces(v, 0..n, &mut hits);
            self.gather(v, 0..n, self.time, false, &[Hits::new(hits)]);
        }
    }

    /// The state a checkpoint holds (see `EngineState`).
    pub fn snapshot(&self) -> EngineState {
        EngineState {
            p: self.p.clone(),
            list: self.list.clone(),
            mass: self.mass.clone(),
            inv_mass: self.inv_mass.clone(),
            inv_inertia: self.inv_inertia.clone(),
            liquid: self.liquid.clone(),
            wall_gn: self.wall_c.iter().map(|c| c.gn).collect(),
            wall_gt: self.wall_c.iter().map(|c| c.gt).collect(),
            slots: self.slots.clone(),
            flags: self.flags.clone(),
            out: self.out.clone(),
            force: self.force.clone(),
            torque: self.torque.clone(),
            nbonds: self.nbonds.clone(),
            wall_hist: self.wall_hist.clone(),
            time: self.time,
            step: self.step,
            any_wet: self.any_wet,
            lost_history: self.lost_history,
            timings: self.timings,
            rolling: if self.params.rolls() { self.slots.iter().map(|s| s.roll).collect() } else { Vec::new() },
            wall_rolling: if self.params.rolls() {
                self.wall_hist.iter().map(|h| h.roll).collect()
            } else {
                Vec::new()
            },
        }
    }

    /// Continue from a snapshot of an engine built from the same scene: the next steps
    /// are bit-identical to those the snapshotted engine would have taken. Errs when the
    /// snapshot's particle count is not this engine's.
    pub fn restore(&mut self, s: EngineState) -> Result<(), String> {
        if s.p.len() != self.len() {
            return Err(format!("the checkpoint holds {} particles, the scene {}", s.p.len(), self.len()));
        }
        (self.p, self.list, self.mass, self.inv_mass, self.inv_inertia) =
            (s.p, s.list, s.mass, s.inv_mass, s.inv_inertia);
        (self.liquid, self.slots, self.flags) = (s.liquid, s.slots, s.flags);
        (self.out, self.force, self.torque, self.nbonds, self.wall_hist) =
            (s.out, s.force, s.torque, s.nbonds, s.wall_hist);
        self.wall_near = vec![NearCache::default(); self.wall_near.len()];
        (self.time, self.step, self.any_wet, self.lost_history, self.timings) =
            (s.time, s.step, s.any_wet, s.lost_history, s.timings);
        // Derived from the radii alone, in the restored order: the constants a checkpoint
        // does not hold (`PairConstants`) made again, the same bits as at the build.
        self.set_dashpots();
        for k in 0..self.slots.len() {
            let (i, j) = (self.list.owner[k] as usize, self.list.nbr[k] as usize);
            self.slots[k].c = self.pair_table.get(i, j, self);
        }
        if !s.rolling.is_empty() {
            if s.rolling.len() != self.slots.len() || s.wall_rolling.len() != self.len() {
                return Err("the checkpoint's rolling torques do not match its contacts".into());
            }
            for (slot, m) in self.slots.iter_mut().zip(s.rolling) {
                slot.roll = m;
            }
            for (h, m) in self.wall_hist.iter_mut().zip(s.wall_rolling) {
                h.roll = m;
            }
        }
        self.share = self.liquid.iter().zip(&self.nbonds).map(|(&l, &n)| laws::liquid_share(l, n)).collect();
        let list = std::mem::take(&mut self.list);
        self.install_list_keeping(list);
        Ok(())
    }

    /// Run the bond passes even in a dry bed (they then find nothing): only to measure
    /// what skipping them saves (BENCHMARKS.md, "Skips").
    pub fn run_all_passes(&mut self) {
        self.any_wet = true;
    }

    pub fn len(&self) -> usize {
        self.p.len()
    }

    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    fn view(&mut self) -> View {
        self.damping.size((self.p.len(), self.slots.len()), &self.params, self.ledger.is_some());
        if self.params.rolls() {
            self.roll_out.resize(self.slots.len(), DVec3::ZERO);
            self.roll_sum.resize(self.p.len(), DVec3::ZERO);
        }
        View {
            pos: Raw::of(&mut self.p.pos),
            vel: Raw::of(&mut self.p.vel),
            omega: Raw::of(&mut self.p.omega),
            force: Raw::of(&mut self.force),
            torque: Raw::of(&mut self.torque),
            slots: Raw::of(&mut self.slots),
            flags: Raw::of(&mut self.flags),
            out: Raw::of(&mut self.out),
            nbonds: Raw::of(&mut self.nbonds),
            share: Raw::of(&mut self.share),
            wall_hist: Raw::of(&mut self.wall_hist),
            wall_near: Raw::of(&mut self.wall_near),
            damp_count: Raw::of(&mut self.damping.count),
            damp_f: Raw::of(&mut self.damping.row_f),
            damp_t: Raw::of(&mut self.damping.row_t),
            damp_walls: Raw::of(&mut self.damping.walls),
            damp_removed: Raw::of(&mut self.damping.removed),
            damp_decays: Raw::of(&mut self.damping.decays),
            damp_wall_decays: Raw::of(&mut self.damping.wall_decays),
            damp_geometry: Raw::of(&mut self.damping.geometry),
            roll_out: Raw::of(&mut self.roll_out),
            roll_sum: Raw::of(&mut self.roll_sum),
        }
    }

    /// Bonds as pairs of particle ids (smaller first), sorted.
    pub fn bonds(&self) -> Vec<(u32, u32)> {
        let mut v: Vec<(u32, u32)> = self.bond_volumes().into_iter().map(|(p, _)| p).collect();
        v.sort_unstable();
        v
    }

    /// Each bond (particle ids, smaller first) with the liquid `V_b` of its last force
    /// pass, sorted by ids.
    pub fn bond_volumes(&self) -> Vec<((u32, u32), f64)> {
        let mut v: Vec<((u32, u32), f64)> = self
            .slots
            .iter()
            .enumerate()
            .filter(|(k, _)| self.flags[*k] & BOND != 0)
            .map(|(k, s)| {
                let (a, b) = (self.p.id[self.list.owner[k] as usize], self.p.id[self.list.nbr[k] as usize]);
                ((a.min(b), a.max(b)), s.vb)
            })
            .collect();
        v.sort_unstable_by_key(|x| x.0);
        v
    }

    /// Wet flags indexed by particle id.
    pub fn wet_by_id(&self) -> Vec<bool> {
        let mut w = vec![false; self.len()];
        for (i, &id) in self.p.id.iter().enumerate() {
            w[id as usize] = self.p.wet[i];
        }
        w
    }

    /// Engine index of each particle id.
    pub fn index_of_id(&self) -> Vec<usize> {
        let mut x = vec![0; self.len()];
        for (i, &id) in self.p.id.iter().enumerate() {
            x[id as usize] = i;
        }
        x
    }

    /// Liquid the engine itself holds: the `V_b` each bond had in the last force pass plus
    /// the films of particles the engine counts as unbonded (m^3). Equals `sum L_i` up to
    /// round-off (docs/model.md 4); the conservation tests check this engine state, where
    /// `liquid_in_bonds_and_films` recomputes it from a bond list for either engine.
    pub fn liquid_held(&self) -> f64 {
        let bonds: f64 = self.bond_volumes().iter().map(|b| b.1).sum();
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

    /// Kinetic, rotational and gravitational energy: the particles' states alone (valid
    /// after a GPU engine's `download`, whose lists the CPU side does not have).
    pub fn energy_without_springs(&self) -> Energy {
        let g = self.params.gravity;
        let mut e = Energy::default();
        for i in 0..self.len() {
            e.kinetic += 0.5 * self.mass[i] * self.p.vel[i].length_squared();
            e.rotational += 0.5 / self.inv_inertia[i] * self.p.omega[i].length_squared();
            e.gravitational -= self.mass[i] * g.dot(self.p.pos[i]);
        }
        e
    }

    /// Kinetic, rotational, elastic (springs) and gravitational energy.
    pub fn energy(&self) -> Energy {
        let prm = &self.params;
        let mut e = self.energy_without_springs();
        for (k, s) in self.slots.iter().enumerate() {
            let (i, j) = (self.list.owner[k] as usize, self.list.nbr[k] as usize);
            let delta = (self.p.pos[j] - self.p.pos[i]).length() - self.p.radius[i] - self.p.radius[j];
            if delta < 0.0 {
                e.elastic += laws::contact_energy(prm, &s.c, delta, s.xi);
            }
        }
        if let Some(d) = &self.drum {
            let pose = d.pose(d.phase(self.time));
            let mut c = [WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
            for i in 0..self.len() {
                let m = d.contacts(self.p.pos[i], self.p.radius[i], &pose, &mut c);
                let h = &self.wall_hist[i];
                for w in &c[..m] {
                    // The wall's spring, where it has one, from the history of the same wall.
                    let xi = (0..h.n as usize).find(|&q| h.wall[q] == w.wall).map_or(DVec3::ZERO, |q| h.xi[q]);
                    e.elastic += laws::contact_energy(prm, &self.wall_c[i], w.delta, xi);
                }
            }
        }
        e
    }

    /// Number of slots in the neighbour list.
    pub fn list_len(&self) -> usize {
        self.list.len()
    }

    /// Forces and torques of the last force pass (what the next half kick uses).
    pub fn forces(&self) -> (&[DVec3], &[DVec3]) {
        (&self.force, &self.torque)
    }

    /// Mass, inverse mass and inverse moment of inertia, and the wall constants of each
    /// particle (engine order).
    pub fn particle_constants(&self) -> ParticleConstants<'_> {
        (&self.mass, &self.inv_mass, &self.inv_inertia, &self.wall_c)
    }

    /// Pair history in engine indices: (i, j, spring seen from i, bond liquid, in
    /// contact, bonded) for every slot that has any.
    pub fn pair_history(&self) -> Vec<(u32, u32, DVec3, f64, bool, bool)> {
        self.slots
            .iter()
            .enumerate()
            .filter(|(k, _)| self.flags[*k] & CONTACT_FLAGS != 0)
            .map(|(k, s)| {
                let fl = self.flags[k];
                (self.list.owner[k], self.list.nbr[k], s.xi, s.vb, fl & CONTACT != 0, fl & BOND != 0)
            })
            .collect()
    }

    /// The rolling torques of `pair_history`'s slots, in its order (each seen from its
    /// slot's owner, whose torque is `-M`; zero without a rolling law).
    pub fn pair_rolls(&self) -> Vec<DVec3> {
        self.slots.iter().zip(&self.flags).filter(|(_, &f)| f & CONTACT_FLAGS != 0).map(|(s, _)| s.roll).collect()
    }

    /// The rolling torques of particle i's wall contacts, in `wall_springs`' order.
    pub fn wall_rolls(&self, i: usize) -> Vec<DVec3> {
        let h = &self.wall_hist[i];
        h.roll[..h.n as usize].to_vec()
    }

    /// Wall springs of particle i: (wall id, spring).
    pub fn wall_springs(&self, i: usize) -> Vec<(u32, DVec3)> {
        let h = &self.wall_hist[i];
        (0..h.n as usize).map(|q| (h.wall[q], h.xi[q])).collect()
    }

    /// The Verlet skin (m).
    pub fn skin(&self) -> f64 {
        self.config.skin
    }

    /// How the engine was configured (the thread count as `run` last used it).
    pub fn config(&self) -> &EngineConfig {
        &self.config
    }

    /// Run on `threads` worker threads from the next `run` (the results are the same
    /// bits with any number).
    pub fn set_threads(&mut self, threads: usize) {
        self.config.threads = threads;
    }

    /// Re-sort the particles in space every `steps` steps (0 = never; ids keep the
    /// user's numbering), with a list build at each.
    pub fn set_reorder_steps(&mut self, steps: u64) {
        self.config.reorder_steps = steps;
    }

    /// Use a Verlet skin of `skin` metres from now on: the list is rebuilt at once (its
    /// history carried over), as the current one is valid only for the old skin.
    pub fn set_skin(&mut self, skin: f64) {
        self.config.skin = skin;
        self.rebuild_serial();
    }

    /// Let the dry contacts' lanes use AVX registers where the processor has them (the
    /// default), or not (to compare: the bits are the same either way).
    pub fn set_avx(&mut self, on: bool) {
        self.avx = on && crate::model::lanes::avx_detected();
    }

    /// Whether the dry contacts' lanes run in AVX registers.
    pub fn avx(&self) -> bool {
        self.avx
    }

    /// Fix how the gather reads the pairs' reverse sides (`Some(true)`: only the slots the
    /// law ran for; `Some(false)`: every reverse slot; `None`: chosen at each build),
    /// from the next build on. The bits are the same either way (tests hold them so).
    #[doc(hidden)]
    pub fn set_gather_by_hits(&mut self, by_hits: Option<bool>) {
        self.gather_override = by_hits;
    }

    /// Keep a `DampingLedger` from the next step on (`None` stops it): the split damping
    /// update's removed energy and the bridges formed and ruptured, for the stress tool.
    /// Costs a serial sum over the particles a step; no effect on the state.
    pub fn set_ledger(&mut self, on: bool) {
        self.ledger = on.then(DampingLedger::default);
    }

    /// Whether the step ends with the split damping update (docs/model.md 6).
    pub fn split(&self) -> bool {
        self.params.viscous == laws::Viscous::Split
    }

    /// Number of contacts (pairs with overlap at the last force pass).
    pub fn contacts(&self) -> usize {
        self.flags.iter().filter(|&&f| f & CONTACT != 0).count()
    }

    /// Pairs overlapping now (`|r_j - r_i|^2 < (R_i + R_j)^2`, the test of
    /// `output::vtk::contact_counts`), from the listed pairs: the list holds every pair
    /// within contact range, so this equals the cell search of the positions at a
    /// fraction of its cost (the thermo line's contacts, every hundredth of a run).
    /// Valid only while this engine steps the particles (not after a GPU download).
    pub fn overlapping_pairs(&self) -> usize {
        let (pos, radius) = (&self.p.pos, &self.p.radius);
        let list = &self.list;
        list.owner
            .iter()
            .zip(&list.nbr)
            .filter(|&(&i, &j)| {
                let (i, j) = (i as usize, j as usize);
                let cut = radius[i] + radius[j];
                (pos[j] - pos[i]).length_squared() < cut * cut
            })
            .count()
    }
}

impl Damping {
    /// Size the scratch for `n` particles (when the split update runs at all).
    /// For `n` particles and `slots` slots; the decays kept are forgotten (a new list,
    /// or a run whose dt may differ).
    fn size(&mut self, (n, slots): (usize, usize), prm: &LawParams, ledger: bool) {
        if prm.viscous != laws::Viscous::Split {
            return;
        }
        self.contacts = prm.damps_contacts();
        self.bonds = prm.viscosity > 0.0;
        self.count.resize(n, 0);
        self.row_f.resize(n, DVec3::ZERO);
        self.row_t.resize(n, DVec3::ZERO);
        self.walls.resize(n, [(DVec3::ZERO, 0.0); WALL_SLOTS]);
        self.removed.resize(if ledger { n } else { 0 }, 0.0);
        for (kept, len) in [(&mut self.decays, slots), (&mut self.wall_decays, n)] {
            kept.clear();
            kept.resize(len, Decay::default());
        }
        self.geometry.resize(slots, (DVec3::ZERO, 0.0));
    }

    /// Whether a pair whose law ran with flags `fl` is damped.
    #[inline(always)]
    fn damps(&self, fl: u8) -> bool {
        (fl & CONTACT != 0 && self.contacts) || (fl & BOND != 0 && self.bonds)
    }
}

/// Liquid in bonds and films from a bond list (ids): `sum over bonds of L_a/n_a + L_b/n_b`
/// plus the liquid of wet particles without a bond (MODEL.md 4), for either engine.
pub fn liquid_in_bonds_and_films(e: &CpuEngine, bonds: &[(u32, u32)]) -> f64 {
    let (bridges, films) = liquid_split(e, bonds);
    bridges + films
}

/// The two parts of `liquid_in_bonds_and_films` (m^3): in bridges (`sum V_b` from the
/// bond counts) and in the films of wet particles without a bond.
pub fn liquid_split(e: &CpuEngine, bonds: &[(u32, u32)]) -> (f64, f64) {
    let idx = e.index_of_id();
    let mut nb = vec![0u32; e.len()];
    for &(a, b) in bonds {
        nb[a as usize] += 1;
        nb[b as usize] += 1;
    }
    let l = |id: u32| e.liquid[idx[id as usize]];
    let bridges = bonds.iter().map(|&(a, b)| laws::bond_volume(l(a), nb[a as usize], l(b), nb[b as usize])).sum();
    let films = (0..e.len() as u32).filter(|&id| nb[id as usize] == 0).map(l).sum();
    (bridges, films)
}
