//! Running steps on the team of threads: `run`, the worker loop that calls the
//! phases between barriers, and the list rebuild shared by the team.

use super::neighbor::{NeighborList, SearchGrid};
use super::team::SpinBarrier;
use super::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, RwLock};
use std::time::Instant;

impl CpuEngine {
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
            reports: (0..threads).map(|_| (AtomicU64::new(u64::MAX), AtomicU64::new(0), AtomicU64::new(0))).collect(),
            view: Mutex::new(None),
            grid: RwLock::new(None),
            rows: (0..threads).map(|_| Mutex::new(Vec::new())).collect(),
            row_len: Mutex::new(Vec::new()),
            next: RwLock::new(None),
            counts: (0..threads).map(|_| Mutex::new((0, 0))).collect(),
            changed: (0..threads).map(|_| Mutex::new(Vec::new())).collect(),
            hits: (0..threads).map(|_| Hits::new(Vec::new())).collect(),
            bridges: (0..threads).map(|_| Mutex::new((0, 0))).collect(),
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

    pub(super) fn instability(&self, bad: u64, step: u64) -> Instability {
        let i = (bad >> 2) as usize;
        let reason = crate::engine::unstable_reason(bad, self.p.radius[i], self.p.pos[i], self.p.vel[i]);
        Instability { step, time: step as f64 * self.params.dt, particle: self.p.id[i], reason }
    }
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
    reports: Vec<(AtomicU64, AtomicU64, AtomicU64)>,
    /// the arrays' current handles (republished after each rebuild)
    view: Mutex<Option<View>>,
    /// the cells of the rebuild in progress
    grid: RwLock<Option<SearchGrid>>,
    /// per thread: rows found in a rebuild
    rows: Vec<Mutex<Vec<u32>>>,
    row_len: Mutex<Vec<u32>>,
    /// the assembled next list and its slot arrays, which the team fills row by row
    next: RwLock<Option<NextList>>,
    /// per thread: (carried, kept) history flags of its rows
    counts: Vec<Mutex<(usize, usize)>>,
    /// per thread: the ends of the bonds its rows formed or broke this step
    changed: Vec<Mutex<Vec<u32>>>,
    /// per thread: the slots of its rows that the pair law ran for this step
    hits: Vec<Hits>,
    /// per thread: the bridges its rows formed and ruptured this step (for the ledger)
    bridges: Vec<Mutex<(u64, u64)>>,
}

/// A list between its assembly and its installation.
struct NextList {
    list: NeighborList,
    slots: Vec<Slot>,
    flags: Vec<u8>,
    /// handles on `slots`/`flags` for the team's disjoint row ranges
    raw: (Raw<Slot>, Raw<u8>),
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
        let rep = e.kick_drift(v, r.clone());
        team.reports[t].0.store(rep.0, Ordering::Relaxed);
        team.reports[t].1.store(rep.1.first.to_bits(), Ordering::Relaxed);
        team.reports[t].2.store(rep.1.second.to_bits(), Ordering::Relaxed);
        team.barrier.wait();
        if t == 0 && k > 0 {
            // Every thread's damping update of the previous step is done.
            (*me.0).fold_ledger();
        }
        let mut bad = u64::MAX;
        let mut moved = Moved::default();
        for (b, m1, m2) in &team.reports {
            bad = bad.min(b.load(Ordering::Relaxed));
            moved.add(f64::from_bits(m1.load(Ordering::Relaxed)));
            moved.add(f64::from_bits(m2.load(Ordering::Relaxed)));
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
        let resort = e.reorder_due(step);
        let rebuild = moved.exceeds(e.skin()) || resort;
        if rebuild {
            team_rebuild(me, team, t, threads, resort);
            v = team.view.lock().unwrap().expect("published");
        }
        let t_rebuild = clock.elapsed().as_secs_f64();
        let e = &*me.0;
        let r = e.bounds[t]..e.bounds[t + 1];
        if e.any_wet {
            let mut mine = team.changed[t].lock().unwrap();
            mine.clear();
            *team.bridges[t].lock().unwrap() = e.bond_update(v, r.clone(), &mut mine);
            drop(mine);
            team.barrier.wait();
            if t == 0 {
                if let Some(l) = &mut (*me.0).ledger {
                    for b in &team.bridges {
                        let (formed, ruptured) = *b.lock().unwrap();
                        (l.bridges_formed, l.bridges_ruptured) =
                            (l.bridges_formed + formed, l.bridges_ruptured + ruptured);
                    }
                }
            }
            // Counted afresh after a rebuild (new slots) and at a run's first step; else
            // only the ends of this step's new and broken bonds can have new counts.
            if rebuild || k == 0 {
                e.bond_count(v, r.clone());
            } else {
                for c in &team.changed {
                    e.bond_recount(v, r.clone(), &c.lock().unwrap());
                }
            }
            team.barrier.wait();
        }
        let t_bonds = clock.elapsed().as_secs_f64();
        // Filled out of its lock: the team's `hits` headers share cache lines, which a
        // push per pair into them would bounce between the cores.
        let mut hits = std::mem::take(&mut *team.hits[t].write().unwrap());
        e.pair_forces(v, r.clone(), &mut hits);
        *team.hits[t].write().unwrap() = hits;
        team.barrier.wait();
        let t_pairs = clock.elapsed().as_secs_f64();
        let time = step as f64 * e.params.dt;
        e.gather(v, r.clone(), time, true, &team.hits);
        let t_gather = clock.elapsed().as_secs_f64();
        if e.split() {
            // docs/model.md 6, split: on the full-step velocities of every particle.
            // Each sweep from the velocities the last left (`damping_sweeps`, docs/model.md 6).
            let sweeps = e.params.damping_sweeps.max(1);
            let h = e.params.dt / sweeps as f64;
            for sweep in 0..sweeps {
                team.barrier.wait();
                e.damp_pairs(v, r.clone(), &team.hits[t].read().unwrap(), h);
                team.barrier.wait();
                e.damp_gather(v, r.clone(), &team.hits, h, sweep == 0);
            }
        }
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
            tm.gather += t_gather - t_pairs;
            tm.damping += t_end - t_gather;
        }
    }
    team.barrier.wait(); // nobody returns while another still gathers
    if t == 0 && n > 0 {
        (*me.0).fold_ledger();
    }
    Ok(())
}

/// The list rebuild on the team: thread 0 sorts into cells (first re-sorting the
/// particles when `resort`), all threads search their own rows, thread 0 assembles the
/// list, all carry the history of their rows over, thread 0 installs it.
unsafe fn team_rebuild(me: EnginePtr, team: &Team, t: usize, threads: usize, resort: bool) {
    team.barrier.wait(); // all drifts done: nobody reads the engine until the next barrier
    if t == 0 {
        let e = &mut *me.0;
        if resort {
            e.reorder();
        }
        *team.grid.write().unwrap() = Some(SearchGrid::new(&e.search_input()));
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
        let (mut slots, mut flags) = e.spare_slots(list.len());
        let raw = (Raw::of(&mut slots), Raw::of(&mut flags));
        *team.next.write().unwrap() = Some(NextList { list, slots, flags, raw });
    }
    team.barrier.wait();
    {
        // Each thread carries the history of its own rows into the next list's slots.
        let e = &*me.0;
        let next = team.next.read().unwrap();
        let next = next.as_ref().expect("assembled");
        let r = e.bounds[t]..e.bounds[t + 1];
        let s = next.list.start[r.start] as usize..next.list.start[r.end] as usize;
        let counts = e.carry_rows(&next.list, r, next.raw.0.part(s.clone()), next.raw.1.part(s));
        *team.counts[t].lock().unwrap() = counts;
    }
    team.barrier.wait();
    if t == 0 {
        let e = &mut *me.0;
        let next = team.next.write().unwrap().take().expect("assembled");
        let counts = team.counts.iter().map(|c| *c.lock().unwrap()).fold((0, 0), |a, c| (a.0 + c.0, a.1 + c.1));
        e.config.threads = threads;
        e.finish_install(next.list, next.slots, next.flags, counts);
        *team.grid.write().unwrap() = None;
        *team.view.lock().unwrap() = Some(e.view());
    }
    team.barrier.wait();
}
