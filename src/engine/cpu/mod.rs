//! The CPU reference engine: f64, Verlet half lists, per-slot pair forces gathered per
//! particle (no atomics, fixed summation order), so the result is the same bits with
//! any number of threads.
//!
//! One step (docs/model.md 7): half kick with the previous forces, drift, rebuild the list if
//! some particle moved half the skin, bond update and liquid counts (docs/model.md 4 a-c),
//! pair forces per slot, then per particle: wall forces, gather, gravity, half kick.
//!
//! The phases are kernels over a range of particles (or of their list rows); `run`
//! executes them on a fixed team of threads (`team.rs`), each owning one range, with a
//! barrier wherever a phase reads what another thread's range wrote:
//! `drift | rebuild? | bonds | counts | pairs | gather` (the bond phases only with wet
//! particles; gather to the next drift needs none, as both touch only own particles).

pub mod neighbor;
pub mod team;

use crate::engine::cpu::neighbor::{CellGrid, NeighborList, SearchInput};
use crate::engine::cpu::team::{balanced_bounds, Raw, SpinBarrier};
use crate::engine::EngineConfig;
use crate::model::drum::{Drum, DrumPose, WallContact};
use crate::model::laws::{self, Bridge, LawParams, PairConstants};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, RwLock};
use std::time::Instant;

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
    /// the pair's constants from the size-class table (`rg` for wet pairs only)
    c: PairConstants,
    /// the bridge of the bond's `vb` (recomputed only when `vb` changes: a cube root
    /// and a root saved per bond and step)
    bridge: Bridge,
}

/// What a slot contributes: force on i (on j the opposite) and `n x Ft` (torque on a
/// member is its radius times this).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
struct SlotOut {
    f: DVec3,
    tq: DVec3,
}

const WALL_SLOTS: usize = 4;

/// Tangential springs of a particle's wall contacts, keyed by wall id.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
struct WallHistory {
    n: u8,
    wall: [u32; WALL_SLOTS],
    xi: [DVec3; WALL_SLOTS],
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
    fn get(&self, i: usize, j: usize, e: &CpuEngine) -> (f64, f64, f64) {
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
    wall_gn: Vec<f64>,
    wall_gt: Vec<f64>,
    slots: Vec<Slot>,
    /// per slot: CONTACT, BOND, WETPAIR, OUT_ZERO. Apart from the slots, so that the
    /// many listed pairs that are apart cost a byte a pass, not a slot's cache line
    flags: Vec<u8>,
    out: Vec<SlotOut>,
    force: Vec<DVec3>,
    torque: Vec<DVec3>,
    /// bonds per particle after the last update (docs/model.md 4 b)
    pub nbonds: Vec<u32>,
    wall_hist: Vec<WallHistory>,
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
}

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
    wall_hist: Raw<WallHistory>,
}

/// What a drift reports: the first unstable particle (index << 2 | reason, or MAX) and
/// the largest squared displacement since the list build.
type DriftReport = (u64, f64);

/// `CpuEngine::particle_constants`: mass, inverse mass, inverse moment of inertia, wall
/// normal and tangential dashpots, per particle.
pub type ParticleConstants<'a> = (&'a [f64], &'a [f64], &'a [f64], &'a [f64], &'a [f64]);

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
            wall_gn: Vec::new(),
            wall_gt: Vec::new(),
            slots: Vec::new(),
            flags: Vec::new(),
            out: Vec::new(),
            force: vec![DVec3::ZERO; n],
            torque: vec![DVec3::ZERO; n],
            nbonds: vec![0; n],
            wall_hist: vec![WallHistory::default(); n],
            time: 0.0,
            step: 0,
            config: config.clone(),
            any_wet: false,
            lost_history: 0,
            timings: PhaseTimes::default(),
            pair_table: PairTable::default(),
            bounds: vec![0, n],
            list: NeighborList::default(),
            params,
            drum,
            p,
        };
        // The first list keeps the caller's order: re-sorts start with the rebuilds of
        // the steps, so an engine's first state is indexed as it was given.
        e.config.reorder_every = 0;
        e.set_density(config.density);
        e.config.reorder_every = config.reorder_every;
        e
    }

    /// Set the density (kg/m^3) of every particle and everything derived from masses.
    fn set_density(&mut self, density: f64) {
        let dt = self.params.dt;
        let v = self.params.viscous;
        self.mass = self.p.radius.iter().map(|&r| laws::sphere_mass(density, r)).collect();
        self.inv_mass = self.mass.iter().map(|m| 1.0 / m).collect();
        self.inv_inertia = self.mass.iter().zip(&self.p.radius).map(|(m, r)| 1.0 / (0.4 * m * r * r)).collect();
        self.wall_gn = self.mass.iter().map(|&m| laws::effective_damping(self.params.gamma_n, m, dt, v)).collect();
        self.wall_gt =
            self.mass.iter().map(|&m| laws::effective_damping(self.params.gamma_t, 2.0 / 7.0 * m, dt, v)).collect();
        self.pair_table = PairTable::new(self);
        self.refresh_wet();
    }

    /// Effective mass and dashpots of a pair, computed from the masses (docs/model.md 6).
    fn pair_constants(&self, i: usize, j: usize) -> (f64, f64, f64) {
        let prm = &self.params;
        let meff = laws::effective_mass(self.mass[i], self.mass[j]);
        (
            meff,
            laws::effective_damping(prm.gamma_n, meff, prm.dt, prm.viscous),
            laws::effective_damping(prm.gamma_t, 2.0 / 7.0 * meff, prm.dt, prm.viscous),
        )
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
                self.bond_rows(v, 0..n);
                self.count_bonds(v, 0..n);
            }
        }
        self.recompute_forces();
    }

    /// The bridges of a freshly wetted bed (docs/model.md, "Bonds at wetting", a choice):
    /// besides the wet pairs in contact, every wet pair whose gap is within the rupture
    /// distance of the bridge it would hold (`bed::wetting_bonds`). Returns the number of
    /// bonds. Call after `refresh_wet` (the wet flags and liquids are set).
    pub fn bond_wetted(&mut self) -> usize {
        let pairs = self.wetting_pairs();
        self.insert_bonds(&pairs);
        let n = self.len();
        let v = self.view();
        unsafe { self.count_bonds(v, 0..n) };
        self.recompute_forces();
        pairs.len()
    }

    /// The consistent bond set of `bond_wetted`, as (i, j) with i < j, engine indices.
    fn wetting_pairs(&self) -> Vec<(u32, u32)> {
        if !self.any_wet {
            return Vec::new();
        }
        let wet: Vec<u32> = (0..self.len() as u32).filter(|&i| self.p.wet[i as usize]).collect();
        crate::experiment::bed::wetting_bonds(&self.p.pos, &self.p.radius, &self.liquid, &wet, self.params.theta)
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
            self.pair_rows(v, 0..n);
            self.gather(v, 0..n, self.time, false);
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
            wall_gn: self.wall_gn.clone(),
            wall_gt: self.wall_gt.clone(),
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
        (self.liquid, self.wall_gn, self.wall_gt, self.slots, self.flags) =
            (s.liquid, s.wall_gn, s.wall_gt, s.slots, s.flags);
        (self.out, self.force, self.torque, self.nbonds, self.wall_hist) =
            (s.out, s.force, s.torque, s.nbonds, s.wall_hist);
        (self.time, self.step, self.any_wet, self.lost_history, self.timings) =
            (s.time, s.step, s.any_wet, s.lost_history, s.timings);
        // Derived from the radii alone, in the restored order.
        self.pair_table = PairTable::new(self);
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
            wall_hist: Raw::of(&mut self.wall_hist),
        }
    }

    /// Pairs are searched within contact range plus the skin; a bond forms only at
    /// contact, so the only pairs interacting farther apart are existing bonds, which
    /// `row` adds from the current list until they break.
    fn search_input(&self) -> SearchInput<'_> {
        SearchInput { pos: &self.p.pos, radius: &self.p.radius, skin: self.config.skin }
    }

    /// Row i of the next list: the cell search, plus the bonds of the current row i.
    fn row(&self, grid: &CellGrid, input: &SearchInput, i: usize, out: &mut Vec<u32>) {
        let first = out.len();
        grid.row(input, i, out);
        if !self.any_wet || !self.p.wet[i] || i + 1 >= self.list.start.len() {
            return;
        }
        for k in self.list.row(i) {
            if self.flags[k] & BOND != 0 {
                let j = self.list.nbr[k];
                if let Err(at) = out[first..].binary_search(&j) {
                    out.insert(first + at, j);
                }
            }
        }
    }

    /// Rebuild the list on the calling thread.
    fn rebuild_serial(&mut self) {
        if self.reorder_due() {
            self.reorder();
        }
        let input = self.search_input();
        let grid = CellGrid::new(&input);
        let mut nbr = Vec::new();
        let mut lens = Vec::with_capacity(self.len());
        for i in 0..self.len() {
            let before = nbr.len();
            self.row(&grid, &input, i, &mut nbr);
            lens.push((nbr.len() - before) as u32);
        }
        let list = NeighborList::assemble(&lens, &[&nbr], &self.p.pos);
        self.install_list(list);
    }

    fn reorder_due(&self) -> bool {
        self.config.reorder_every > 0 && self.list.builds.is_multiple_of(self.config.reorder_every)
    }

    /// Carry springs and bonds from the current list to `list`, and make it current.
    fn install_list(&mut self, mut list: NeighborList) {
        list.builds = self.list.builds + 1;
        let map = list.map_from(&self.list);
        let old = std::mem::take(&mut self.slots);
        let old_flags = std::mem::take(&mut self.flags);
        let carried = old_flags.iter().filter(|&&f| f & CONTACT_FLAGS != 0).count();
        let wet = &self.p.wet;
        let mut flags = Vec::with_capacity(list.len());
        let slots: Vec<Slot> = (0..list.len())
            .map(|s| {
                let (i, j) = (list.owner[s] as usize, list.nbr[s] as usize);
                let (meff, gn, gt) = self.pair_table.get(i, j, self);
                let wetpair = wet[i] && wet[j];
                let mut slot = Slot { c: PairConstants { meff, gn, gt, rg: 0.0 }, ..Default::default() };
                let mut fl = OUT_ZERO | if wetpair { WETPAIR } else { 0 };

                if wetpair {
                    slot.c.rg = laws::pair_radii(self.p.radius[i], self.p.radius[j]).rg;
                }
                let m = map[s];
                if m != u32::MAX {
                    let o = &old[m as usize];
                    slot.xi = o.xi;
                    slot.vb = o.vb;
                    slot.bridge = o.bridge;

                    fl |= old_flags[m as usize] & CONTACT_FLAGS;
                    if fl & WETPAIR == 0 {
                        fl &= !BOND;
                    }
                }
                flags.push(fl);
                slot
            })
            .collect();
        let kept = flags.iter().filter(|&&f| f & CONTACT_FLAGS != 0).count();
        self.lost_history += carried.saturating_sub(kept) as u64;
        self.slots = slots;
        self.flags = flags;
        self.out = vec![SlotOut::default(); list.len()];

        let n = self.len();
        let t = self.config.threads.max(1);
        // Balance the team by the work of a particle: its slots (both ends) plus itself.
        self.bounds = balanced_bounds(
            (0..n).map(|i| (list.start[i + 1] - list.start[i] + list.rstart[i + 1] - list.rstart[i]) as u64 + 4),
            n,
            t,
        );
        self.list = list;
    }

    /// Permute the particles into cell order (memory locality), carrying every
    /// per-particle array and the current list's history along.
    fn reorder(&mut self) {
        let n = self.len();
        let grid = CellGrid::new(&self.search_input());
        let mut perm: Vec<u32> = (0..n as u32).collect();
        perm.sort_by_key(|&i| (grid.key(self.p.pos[i as usize]), i));
        let mut inv = vec![0u32; n];
        for (a, &i) in perm.iter().enumerate() {
            inv[i as usize] = a as u32;
        }
        fn apply<T: Clone>(v: &mut Vec<T>, perm: &[u32]) {
            *v = perm.iter().map(|&i| v[i as usize].clone()).collect();
        }
        let p = &mut self.p;
        apply(&mut p.id, &perm);
        apply(&mut p.pos, &perm);
        apply(&mut p.vel, &perm);
        apply(&mut p.omega, &perm);
        apply(&mut p.radius, &perm);
        apply(&mut p.wet, &perm);
        apply(&mut self.mass, &perm);
        apply(&mut self.inv_mass, &perm);
        apply(&mut self.inv_inertia, &perm);
        apply(&mut self.liquid, &perm);
        apply(&mut self.wall_gn, &perm);
        apply(&mut self.wall_gt, &perm);
        apply(&mut self.force, &perm);
        apply(&mut self.torque, &perm);
        apply(&mut self.nbonds, &perm);
        apply(&mut self.wall_hist, &perm);
        if !self.pair_table.class.is_empty() {
            apply(&mut self.pair_table.class, &perm);
        }
        // The old list in the new numbering, rows sorted again; a pair whose ends swap
        // roles sees its spring from the other side (xi -> -xi).
        let old = std::mem::take(&mut self.list);
        let mut pairs: Vec<(u32, u32, u32, bool)> = old
            .pairs()
            .into_iter()
            .enumerate()
            .map(|(s, (i, j))| {
                let (a, b) = (inv[i as usize], inv[j as usize]);
                if a < b {
                    (a, b, s as u32, false)
                } else {
                    (b, a, s as u32, true)
                }
            })
            .collect();
        pairs.sort_unstable();
        let mut lens = vec![0u32; n];
        for p in &pairs {
            lens[p.0 as usize] += 1;
        }
        let nbr: Vec<u32> = pairs.iter().map(|p| p.1).collect();
        let mut renumbered = NeighborList::assemble(&lens, &[&nbr], &self.p.pos);
        renumbered.builds = old.builds;
        self.slots = pairs
            .iter()
            .map(|&(_, _, s, flip)| {
                let mut slot = self.slots[s as usize];
                if flip {
                    slot.xi = -slot.xi;
                }
                slot
            })
            .collect();
        self.flags = pairs.iter().map(|&(_, _, s, _)| self.flags[s as usize]).collect();
        self.list = renumbered;
    }

    // ---- Phase kernels. Each works on its own range and reads shared arrays through
    // the view; callers uphold the barrier protocol of `View`. ----

    /// Half kick with the stored forces, then drift; stability checks (docs/model.md 7).
    unsafe fn drift(&self, v: View, r: Range<usize>) -> DriftReport {
        let dt = self.params.dt;
        let half = 0.5 * dt;
        let (pos, vel, omega) = (v.pos.part(r.clone()), v.vel.part(r.clone()), v.omega.part(r.clone()));
        let (force, torque) = (v.force.part(r.clone()), v.torque.part(r.clone()));
        let mut report: DriftReport = (u64::MAX, 0.0);
        for (k, i) in r.enumerate() {
            let (x, u, w) = (&mut pos[k], &mut vel[k], &mut omega[k]);
            *u += half * self.inv_mass[i] * force[k];
            *w += half * self.inv_inertia[i] * torque[k];
            let dx = dt * *u;
            *x += dx;
            let code = if !(x.is_finite() && w.is_finite()) {
                1
            } else if dx.length_squared() > self.p.radius[i] * self.p.radius[i] {
                2
            } else if self.drum.as_ref().is_some_and(|d| d.escaped(*x)) {
                3
            } else {
                0
            };
            if code != 0 && report.0 == u64::MAX {
                report.0 = ((i as u64) << 2) | code;
            }
            report.1 = report.1.max((*x - self.list.ref_pos[i]).length_squared());
        }
        report
    }

    /// docs/model.md 4 (a): form bonds at contact, break them beyond the rupture distance of
    /// their previous liquid; rows `r`.
    unsafe fn bond_rows(&self, v: View, r: Range<usize>) {
        let pos = v.pos.all();
        let radius = &self.p.radius;
        let list = &self.list;
        let base = list.start[r.start] as usize;
        let end = list.start[r.end] as usize;
        let (slots, flags) = (v.slots.part(base..end), v.flags.part(base..end));
        for i in r {
            if !self.p.wet[i] {
                continue; // a dry particle's row has no wet pair
            }
            for k in list.row(i) {
                let fl = &mut flags[k - base];
                if *fl & WETPAIR == 0 {
                    continue;
                }
                let s = &mut slots[k - base];
                let j = list.nbr[k] as usize;
                let delta = (pos[j] - pos[i]).length() - radius[i] - radius[j];
                if *fl & BOND != 0 {
                    // Newly formed bonds (vb = 0) are in contact: nothing to break.
                    if s.vb > 0.0 && delta > s.bridge.d_rupt {
                        *fl &= !BOND;
                        s.vb = 0.0;
                    }
                } else if delta <= 0.0 {
                    *fl |= BOND;
                    s.vb = 0.0;
                }
            }
        }
    }

    /// docs/model.md 4 (b): bonds per particle, particles `r`.
    unsafe fn count_bonds(&self, v: View, r: Range<usize>) {
        let flags = v.flags.all();
        let nb = v.nbonds.part(r.clone());
        let list = &self.list;
        for (k, i) in r.enumerate() {
            if !self.p.wet[i] {
                nb[k] = 0;
                continue;
            }
            let mut c = 0;

            for s in list.row(i) {
                c += (flags[s] & BOND != 0) as u32;
            }
            for &s in list.reverse(i) {
                c += (flags[s as usize] & BOND != 0) as u32;
            }
            nb[k] = c;
        }
    }

    /// Pair forces of rows `r` into their slots (docs/model.md 3-6), bond liquid (docs/model.md 4 c).
    unsafe fn pair_rows(&self, v: View, r: Range<usize>) {
        let prm = &self.params;
        let (pos, vel, omega) = (v.pos.all(), v.vel.all(), v.omega.all());
        let nbonds = v.nbonds.all();
        let (radius, liquid) = (&self.p.radius, &self.liquid);
        let list = &self.list;
        let base = list.start[r.start] as usize;
        let end = list.start[r.end] as usize;
        let (slots, outs, flags) = (v.slots.part(base..end), v.out.part(base..end), v.flags.part(base..end));
        // The owner's side of its row, summed here in row order while the outputs are in
        // registers (the gather then reads only the reverse slots). `force`/`torque` are
        // free between the drift's half kick and the gather, which completes them.
        let (row_f, row_t) = (v.force.part(r.clone()), v.torque.part(r.clone()));
        let first = r.start;
        for i in r {
            let (ri, rad_i) = (pos[i], radius[i]);
            let (mut sf, mut st) = (DVec3::ZERO, DVec3::ZERO);
            for k in list.row(i) {
                let j = list.nbr[k] as usize;
                let fl = &mut flags[k - base];
                let rsum = rad_i + radius[j];
                let bonded = *fl & BOND != 0;
                let d2 = (pos[j] - ri).length_squared();
                if d2 >= rsum * rsum && !bonded {
                    // Apart and unbonded: the spring is deleted (docs/model.md 3); a spring is
                    // non-zero only after a contact. Most listed pairs are apart and
                    // stay so: they touch only their flags.
                    if *fl & CONTACT != 0 {
                        slots[k - base].xi = DVec3::ZERO;
                    }
                    if *fl & OUT_ZERO == 0 {
                        outs[k - base] = SlotOut::default();
                    }
                    *fl = (*fl & !CONTACT) | OUT_ZERO;
                    continue;
                }
                let s = &mut slots[k - base];
                let o = &mut outs[k - base];
                *fl &= !OUT_ZERO;
                let kin = laws::pair_kinematics(ri, pos[j], vel[i], vel[j], omega[i], omega[j], rad_i, radius[j]);
                let bridge = bonded.then(|| {
                    let vb = laws::bond_volume(liquid[i], nbonds[i], liquid[j], nbonds[j]);
                    if vb != s.vb || s.bridge.d_rupt == 0.0 {
                        let pr = laws::pair_radii(rad_i, radius[j]);
                        s.vb = vb;
                        s.bridge.d_rupt = laws::rupture_distance(prm.theta, vb);
                        s.bridge.lambda = laws::capillary_lambda(prm.lambda_c, pr.ratio, vb, pr.rh);
                    }
                    s.bridge
                });
                let pf = laws::pair_force(prm, &kin, &s.c, bridge, s.xi);
                s.xi = pf.xi;
                *fl = if pf.contact { *fl | CONTACT } else { *fl & !CONTACT };
                let (f_normal, ft) = (pf.f_normal, pf.ft);
                o.f = -f_normal * kin.n + ft;
                o.tq = kin.n.cross(ft);
                sf += o.f;
                st += o.tq;
            }
            row_f[i - first] = sf;
            row_t[i - first] = st;
        }
    }

    /// Per particle of `r`: walls, gather of pair forces, gravity; with `kick`, the
    /// second half kick of velocity Verlet.
    unsafe fn gather(&self, v: View, r: Range<usize>, time: f64, kick: bool) {
        let prm = &self.params;
        let half = 0.5 * prm.dt;
        let drum = self.drum.as_ref();
        let pose = drum.map(|d| d.pose(d.phase(time)));
        let list = &self.list;
        let out = v.out.all();

        let pos = v.pos.part(r.clone());
        let (vel, omega) = (v.vel.part(r.clone()), v.omega.part(r.clone()));
        let (force, torque) = (v.force.part(r.clone()), v.torque.part(r.clone()));
        let hist = v.wall_hist.part(r.clone());
        for (k, i) in r.enumerate() {
            // The row's sums from the pair pass (in `force`/`torque`), then the reverse
            // slots: a fixed order whatever the thread partition.
            let mut f = self.mass[i] * prm.gravity + force[k];
            let mut tq = torque[k];
            for &s in list.reverse(i) {
                f -= out[s as usize].f;
                tq += out[s as usize].tq;
            }
            let mut t = self.p.radius[i] * tq;
            if let (Some(d), Some(pose)) = (drum, &pose) {
                let (wf, wt) = wall_forces(
                    d,
                    pose,
                    prm,
                    pos[k],
                    vel[k],
                    omega[k],
                    self.p.radius[i],
                    self.wall_gn[i],
                    self.wall_gt[i],
                    &mut hist[k],
                );
                f += wf;
                t += wt;
            }
            force[k] = f;
            torque[k] = t;
            if kick {
                vel[k] += half * self.inv_mass[i] * f;
                omega[k] += half * self.inv_inertia[i] * t;
            }
        }
    }

    /// One velocity-Verlet step (see `run`).
    pub fn step(&mut self) -> Result<(), Instability> {
        self.run(1)
    }

    /// Run `n` steps on the team of `self.config.threads` threads, stopping at the first
    /// instability; the state is then left as it was after that step's drift.
    pub fn run(&mut self, n: u64) -> Result<(), Instability> {
        let threads = self.config.threads.clamp(1, (self.len() / 256).max(1));
        if threads != self.bounds.len() - 1 {
            self.config.threads = threads;
            let list = std::mem::take(&mut self.list);
            self.install_list_keeping(list);
        }
        let team = Team {
            barrier: SpinBarrier::new(threads),
            reports: (0..threads).map(|_| (AtomicU64::new(u64::MAX), AtomicU64::new(0))).collect(),
            view: Mutex::new(None),
            grid: RwLock::new(None),
            rows: (0..threads).map(|_| Mutex::new(Vec::new())).collect(),
            row_len: Mutex::new(Vec::new()),
        };
        let me = EnginePtr(self as *mut CpuEngine);
        let result = std::thread::scope(|s| {
            for t in 1..threads {
                let team = &team;
                s.spawn(move || {
                    let me = me;
                    // Safety: see `worker`.
                    unsafe { worker(me, team, t, n) }
                });
            }
            unsafe { worker(me, &team, 0, n) }
        });
        result.map_err(|(bad, step)| self.instability(bad, step))
    }

    /// The list object is kept but the partition is recomputed for a new team size.
    fn install_list_keeping(&mut self, list: NeighborList) {
        let n = self.len();
        self.bounds = balanced_bounds(
            (0..n).map(|i| {
                (list.start.get(i + 1).unwrap_or(&0) - list.start.get(i).unwrap_or(&0)) as u64
                    + (list.rstart.get(i + 1).unwrap_or(&0) - list.rstart.get(i).unwrap_or(&0)) as u64
                    + 4
            }),
            n,
            self.config.threads,
        );
        self.list = list;
    }

    fn instability(&self, bad: u64, step: u64) -> Instability {
        let i = (bad >> 2) as usize;
        let reason = match bad & 3 {
            1 => "has a non-finite position or spin (NaN or infinity)".to_string(),
            2 => format!(
                "moved more than its radius ({:.3e} m) in one step (speed {:.3e} m/s)",
                self.p.radius[i],
                self.p.vel[i].length()
            ),
            _ => format!("left the drum (centre at {:?} m)", self.p.pos[i].to_array()),
        };
        Instability { step, time: step as f64 * self.params.dt, particle: self.p.id[i], reason }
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

    /// Forces and torques of the last force pass (what the next half kick uses).
    pub fn forces(&self) -> (&[DVec3], &[DVec3]) {
        (&self.force, &self.torque)
    }

    /// Mass, inverse mass and inverse moment of inertia, and the wall dashpots of each
    /// particle (engine order).
    pub fn particle_constants(&self) -> ParticleConstants<'_> {
        (&self.mass, &self.inv_mass, &self.inv_inertia, &self.wall_gn, &self.wall_gt)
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

    /// Re-sort the particles in space every `builds` list builds (0 = never; ids keep
    /// the user's numbering).
    pub fn set_reorder_every(&mut self, builds: u64) {
        self.config.reorder_every = builds;
    }

    /// Number of contacts (pairs with overlap at the last force pass).
    pub fn contacts(&self) -> usize {
        self.flags.iter().filter(|&&f| f & CONTACT != 0).count()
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

/// The engine as the team sees it.
#[derive(Clone, Copy)]
struct EnginePtr(*mut CpuEngine);
// Safety: the team protocol in `worker` decides who touches what.
unsafe impl Send for EnginePtr {}
unsafe impl Sync for EnginePtr {}

/// What the team threads share besides the engine.
struct Team {
    barrier: SpinBarrier,
    /// per thread: the drift report of the current step
    reports: Vec<(AtomicU64, AtomicU64)>,
    /// the arrays' current handles (republished after each rebuild)
    view: Mutex<Option<View>>,
    /// the cells of the rebuild in progress
    grid: RwLock<Option<CellGrid>>,
    /// per thread: rows found in a rebuild
    rows: Vec<Mutex<Vec<u32>>>,
    row_len: Mutex<Vec<u32>>,
}

/// One team thread's loop over `n` steps. Thread 0 is the caller; it alone mutates the
/// engine's structure (rebuilds, counters) while the others wait at a barrier. Returns
/// the unstable particle code and step, if any.
///
/// # Safety
/// `me` must point to an engine that outlives the call and is accessed by nobody else;
/// all team threads run this with the same `n`.
unsafe fn worker(me: EnginePtr, team: &Team, t: usize, n: u64) -> Result<(), (u64, u64)> {
    let threads = team.reports.len();
    if t == 0 {
        let e = &mut *me.0;
        *team.view.lock().unwrap() = Some(e.view());
    }
    team.barrier.wait(); // the view is published before anything moves
    let mut v = team.view.lock().unwrap().expect("published");
    let start_step = (*me.0).step;
    for k in 0..n {
        let e = &*me.0;
        let r = e.bounds[t]..e.bounds[t + 1];
        let clock = Instant::now();
        let rep = e.drift(v, r.clone());
        team.reports[t].0.store(rep.0, Ordering::Relaxed);
        team.reports[t].1.store(rep.1.to_bits(), Ordering::Relaxed);
        team.barrier.wait();
        let mut bad = u64::MAX;
        let mut moved2: f64 = 0.0;
        for (b, m) in &team.reports {
            bad = bad.min(b.load(Ordering::Relaxed));
            moved2 = moved2.max(f64::from_bits(m.load(Ordering::Relaxed)));
        }
        let step = start_step + k + 1;
        if bad != u64::MAX {
            if t == 0 {
                let e = &mut *me.0;
                e.step = step;
                e.time = step as f64 * e.params.dt;
            }
            return Err((bad, step));
        }
        let t_drift = clock.elapsed().as_secs_f64();
        let half_skin = 0.5 * e.skin();
        if moved2 > half_skin * half_skin {
            team_rebuild(me, team, t, threads);
            v = team.view.lock().unwrap().expect("published");
        }
        let t_rebuild = clock.elapsed().as_secs_f64();
        let e = &*me.0;
        let r = e.bounds[t]..e.bounds[t + 1];
        if e.any_wet {
            e.bond_rows(v, r.clone());
            team.barrier.wait();
            e.count_bonds(v, r.clone());
            team.barrier.wait();
        }
        let t_bonds = clock.elapsed().as_secs_f64();
        e.pair_rows(v, r.clone());
        team.barrier.wait();
        let t_pairs = clock.elapsed().as_secs_f64();
        let time = step as f64 * e.params.dt;
        e.gather(v, r, time, true);
        if t == 0 {
            // Only thread 0 writes these scalars; the others never read them mid-run.
            let e = &mut *me.0;
            e.step = step;
            e.time = time;
            let tm = &mut e.timings;
            let t_end = clock.elapsed().as_secs_f64();
            tm.drift += t_drift;
            tm.neighbor += t_rebuild - t_drift;
            tm.bonds += t_bonds - t_rebuild;
            tm.pairs += t_pairs - t_bonds;
            tm.gather += t_end - t_pairs;
        }
    }
    team.barrier.wait(); // nobody returns while another still gathers
    Ok(())
}

/// The list rebuild on the team: thread 0 sorts into cells (and reorders), all threads
/// search their own rows, thread 0 assembles and carries the history over.
unsafe fn team_rebuild(me: EnginePtr, team: &Team, t: usize, threads: usize) {
    team.barrier.wait(); // all drifts done: nobody reads the engine until the next barrier
    if t == 0 {
        let e = &mut *me.0;
        if e.reorder_due() {
            e.reorder();
        }
        *team.grid.write().unwrap() = Some(CellGrid::new(&e.search_input()));
        *team.row_len.lock().unwrap() = vec![0; e.len()];
    }
    team.barrier.wait();
    {
        let e = &*me.0;
        let input = e.search_input();
        let grid = team.grid.read().unwrap();
        let grid = grid.as_ref().expect("grid built");
        let r = e.bounds[t]..e.bounds[t + 1];
        let mut rows = Vec::new();
        let mut lens = Vec::with_capacity(r.len());
        for i in r.clone() {
            let before = rows.len();
            e.row(grid, &input, i, &mut rows);
            lens.push((rows.len() - before) as u32);
        }
        team.row_len.lock().unwrap()[r].copy_from_slice(&lens);
        *team.rows[t].lock().unwrap() = rows;
    }
    team.barrier.wait();
    if t == 0 {
        let e = &mut *me.0;
        let lens = std::mem::take(&mut *team.row_len.lock().unwrap());
        let rows: Vec<Vec<u32>> = team.rows.iter().map(|m| std::mem::take(&mut *m.lock().unwrap())).collect();
        let chunks: Vec<&[u32]> = rows.iter().map(|r| r.as_slice()).collect();
        let list = NeighborList::assemble(&lens, &chunks, &e.p.pos);
        e.config.threads = threads;
        e.install_list(list);
        *team.grid.write().unwrap() = None;
        *team.view.lock().unwrap() = Some(e.view());
    }
    team.barrier.wait();
}

/// docs/model.md 8: the contact laws of section 3 against every wall the sphere overlaps,
/// with the wall's velocity `Omega x r` at the contact point and `m_eff = m_i`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn wall_forces(
    d: &Drum,
    pose: &DrumPose,
    prm: &LawParams,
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
        let old = (0..hist.n as usize).find(|&q| hist.wall[q] == wc.wall).map(|q| hist.xi[q]).unwrap_or(DVec3::ZERO);
        let laws::Contact { fnc, ft, xi } = laws::contact_force(prm, wc.n, wc.delta, ut, vn, gn, gt, old);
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
