//! Runs that share one GPU ensemble (docs/gpu.md, Ensembles): each run keeps its own
//! thread, loop, outputs and schedule, and holds a `Seat`; the `Hub` steps the ensemble
//! when every member still running waits for steps, by the fewest any of them asked for,
//! so each member takes exactly the steps it asks for and, between its calls, stands
//! still while the others wait for it (a rendezvous: the runs go in lockstep).

use crate::engine::cpu::CpuEngine;
use crate::engine::gpu::engine::{GpuEngine, GpuOptions, MemberShape, Precision};
use crate::engine::gpu::{GpuContext, GpuError};
use crate::engine::Stop;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// The shared ensemble and the members' requests.
pub struct Hub {
    state: Mutex<HubState>,
    turn: Condvar,
}

struct HubState {
    /// until every member has joined: the device, how to build, the shapes so far
    ctx: Option<GpuContext>,
    opt: GpuOptions,
    shapes: Vec<Option<(MemberShape, Precision, u32)>>,
    engine: Option<GpuEngine>,
    error: Option<String>,
    /// per member: in the ensemble (joined, or about to: false once it leaves without
    /// joining; it then has no index there), still running (waited for), steps it waits
    /// for (0: not waiting), the outcome of its last request
    seated: Vec<bool>,
    running: Vec<bool>,
    want: Vec<u64>,
    outcome: Vec<Option<Result<(), Stop>>>,
}

impl Hub {
    /// A hub for `members` runs on `ctx` (with SHADER_F64 where the adapter has it: the
    /// members may need the mixed kernels). The ensemble runs in `opt`'s workgroup size,
    /// in its precision or the most any member asks for, and with the most slots any
    /// member asks for.
    pub fn new(ctx: GpuContext, opt: GpuOptions, members: usize) -> Arc<Hub> {
        Arc::new(Hub {
            state: Mutex::new(HubState {
                ctx: Some(ctx),
                opt,
                shapes: (0..members).map(|_| None).collect(),
                engine: None,
                error: None,
                seated: vec![true; members],
                running: vec![true; members],
                want: vec![0; members],
                outcome: (0..members).map(|_| None).collect(),
            }),
            turn: Condvar::new(),
        })
    }

    fn lock(&self) -> MutexGuard<'_, HubState> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The adapter's name (for the runs' labels).
    pub fn adapter(&self) -> String {
        let s = self.lock();
        s.ctx
            .as_ref()
            .map(|c| c.adapter.name.clone())
            .or(s.engine.as_ref().map(|g| g.ctx.adapter.name.clone()))
            .unwrap_or_default()
    }

    /// The device back once every seat has gone (None while one is held).
    pub fn into_context(self: Arc<Self>) -> Option<GpuContext> {
        let s = Arc::try_unwrap(self).ok()?.state.into_inner().unwrap_or_else(|p| p.into_inner());
        s.ctx.or(s.engine.map(|g| g.ctx))
    }

    /// Member `k` leaves before taking its seat (its run ends early): it is not waited
    /// for, nor given an index in the ensemble.
    pub fn leave(&self, k: usize) {
        let mut s = self.lock();
        s.running[k] = false;
        s.want[k] = 0;
        s.seated[k] = false;
        s.build_if_ready();
        s.step_if_all_wait();
        self.turn.notify_all();
    }

    /// Member `k`'s seat (dropping it leaves the ensemble).
    pub fn seat(self: &Arc<Self>, k: usize) -> Seat {
        Seat { hub: self.clone(), k, joined: false }
    }
}

impl HubState {
    /// Build the ensemble once every seated member has given its shape.
    fn build_if_ready(&mut self) {
        if self.engine.is_some() || self.error.is_some() {
            return;
        }
        let ready = self.seated.iter().zip(&self.shapes).all(|(s, sh)| !s || sh.is_some());
        if !ready || self.shapes.iter().all(|s| s.is_none()) {
            return;
        }
        // The ensemble holds the joined members in their order.
        let asked = self.shapes.iter().flatten().map(|s| s.1);
        let precision = asked.chain([self.opt.precision]).max().unwrap_or_default();
        let slots = self.shapes.iter().flatten().map(|s| s.2).max().unwrap_or(self.opt.slots);
        // The liquid passes always: members are wetted after settling.
        let opt = GpuOptions { precision, slots, all_passes: true, ..self.opt };
        let shapes: Vec<MemberShape> = self.shapes.iter_mut().filter_map(|s| s.take()).map(|s| s.0).collect();
        let ctx = self.ctx.take().expect("the device until the ensemble is built");
        match GpuEngine::allocate(ctx, shapes, &opt) {
            Ok(g) => self.engine = Some(g),
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    /// Member `k`'s index in the ensemble (members that left before joining have none).
    fn slot(&self, k: usize) -> usize {
        slot_of(&self.seated, k)
    }

    /// Step the ensemble by the fewest steps any running member waits for, once all of
    /// them wait; the members' outcomes set.
    fn step_if_all_wait(&mut self) {
        let Some(g) = self.engine.as_mut() else { return };
        let waiting: Vec<usize> = (0..self.want.len()).filter(|&k| self.running[k]).collect();
        if waiting.is_empty() || waiting.iter().any(|&k| self.want[k] == 0) {
            return;
        }
        let n = waiting.iter().map(|&k| self.want[k]).min().unwrap_or(0);
        let slots: Vec<usize> = waiting.iter().map(|&k| slot_of(&self.seated, k)).collect();
        let before: Vec<u64> = slots.iter().map(|&m| g.step_of(m)).collect();
        let result = g.run(n);
        for (i, &k) in waiting.iter().enumerate() {
            let did = g.step_of(slots[i]) - before[i];
            self.want[k] -= did.min(self.want[k]);
            match &result {
                Err(Stop::Unstable(inst)) if g.unstable_member() == Some(slots[i]) => {
                    self.outcome[k] = Some(Err(Stop::Unstable(inst.clone())));
                    self.want[k] = 0;
                }
                Err(Stop::Capacity(m)) => {
                    self.outcome[k] = Some(Err(Stop::Capacity(m.clone())));
                    self.want[k] = 0;
                }
                _ if self.want[k] == 0 => self.outcome[k] = Some(Ok(())),
                _ => {}
            }
        }
        if let Err(Stop::Unstable(_)) = result {
            // The unstable member steps no more; the others go on.
            if let Some(m) = g.unstable_member() {
                g.retire(m);
            }
            g.clear_unstable();
        }
    }
}

/// Member `k`'s index among the seated.
fn slot_of(seated: &[bool], k: usize) -> usize {
    seated[..k].iter().filter(|&&s| s).count()
}

/// A run's place in a hub's ensemble.
pub struct Seat {
    hub: Arc<Hub>,
    k: usize,
    joined: bool,
}

impl Seat {
    /// Join with the run's engine, the precision and the list slots it asks for: waits
    /// until every member still seated has joined, then the ensemble is built (by
    /// whichever comes last, in the most precision and slots any member asks for) and
    /// this member's state uploaded. Returns the ensemble's precision and slots.
    pub fn join(&mut self, e: &CpuEngine, precision: Precision, slots: u32) -> Result<(Precision, u32), GpuError> {
        let mut s = self.hub.lock();
        s.shapes[self.k] = Some((GpuEngine::shape(e), precision, slots));
        self.joined = true;
        s.build_if_ready();
        self.hub.turn.notify_all();
        while s.engine.is_none() && s.error.is_none() {
            s = self.hub.turn.wait(s).unwrap_or_else(|p| p.into_inner());
        }
        if let Some(err) = &s.error {
            return Err(GpuError(format!("the study's GPU ensemble: {err}")));
        }
        let m = s.slot(self.k);
        let g = s.engine.as_mut().expect("built");
        g.set_member(m, e)?;
        Ok((g.precision(), g.slots()))
    }

    /// `n` steps of this member (the others step too, as they ask).
    pub fn run(&self, n: u64) -> Result<(), Stop> {
        if n == 0 {
            return Ok(());
        }
        let mut s = self.hub.lock();
        s.want[self.k] = n;
        s.outcome[self.k] = None;
        loop {
            s.step_if_all_wait();
            if let Some(out) = s.outcome[self.k].take() {
                self.hub.turn.notify_all();
                return out;
            }
            self.hub.turn.notify_all();
            s = self.hub.turn.wait(s).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// With the ensemble (the hub's lock held): this member's index and the engine.
    pub fn with<T>(&self, f: impl FnOnce(usize, &mut GpuEngine) -> T) -> T {
        let mut s = self.hub.lock();
        let m = s.slot(self.k);
        f(m, s.engine.as_mut().expect("joined"))
    }

    /// The members of the ensemble and this one's index there.
    pub fn place(&self) -> (usize, usize) {
        self.with(|m, g| (g.members(), m))
    }
}

impl Drop for Seat {
    /// Leaving: a member that never joined is not waited for (nor given an index); one
    /// that did takes no more steps (its particles stay as they are).
    fn drop(&mut self) {
        if !self.joined {
            return self.hub.leave(self.k);
        }
        let mut s = self.hub.lock();
        s.running[self.k] = false;
        s.want[self.k] = 0;
        let m = s.slot(self.k);
        if let Some(g) = s.engine.as_mut() {
            g.retire(m);
        }
        s.step_if_all_wait();
        self.hub.turn.notify_all();
    }
}
