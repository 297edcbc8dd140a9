//! The split treatment's damping update (docs/model.md 6, split), after the step's
//! conservative forces and second half kick, on the full-step velocities: `damp_pairs`
//! (each damped pair's impulse, `laws::pair_damping` with `laws::split_mass`, into its slot
//! and the owner's row sum) and `damp_gather` (per particle: its row, the reverse sides in
//! slot order, its walls; the velocity change). Every impulse is computed from the same
//! velocities and each particle's sum has a fixed order, so the bits do not depend on the
//! thread count; the names are the GPU's (`damp`, shaders/step/damping.wgsl).

use super::*;

impl CpuEngine {
    /// Add to the damped-pair counts of the particles of `r` their reverse sides: the
    /// slots the law ran for this step (every thread's `hits`, or every reverse slot whose
    /// output is not zero) whose pair is damped.
    pub(super) unsafe fn count_damped_reverse(&self, v: View, r: Range<usize>, hits: &[Hits]) {
        let (flags, list, damp) = (v.flags.all(), &self.list, &self.damping);
        let count = v.damp_count.part(r.clone());
        if self.gather_by_hits {
            for h in hits {
                for &k in h.read().unwrap().iter() {
                    let j = (list.nbr[k as usize] as usize).wrapping_sub(r.start);
                    if j < count.len() && damp.damps(flags[k as usize]) {
                        count[j] += 1;
                    }
                }
            }
        } else {
            for (c, i) in count.iter_mut().zip(r) {
                for &s in list.reverse(i) {
                    let fl = flags[s as usize];
                    *c += (fl & OUT_ZERO == 0 && damp.damps(fl)) as u32;
                }
            }
        }
    }

    /// The impulses of the slots in `hits` (this thread's, the slots the law ran for, in
    /// slot order) into their outputs (zero for a pair without damping), and each owner's
    /// row sum into `damp_f`/`damp_t` for the particles of `r`.
    pub(super) unsafe fn damp_pairs(&self, v: View, r: Range<usize>, hits: &[u32], dt: f64) {
        let (vel, omega, geometry) = (v.vel.all(), v.omega.all(), v.damp_geometry.all());
        let (flags, slots, count) = (v.flags.all(), v.slots.all(), v.damp_count.all());
        let (row_f, row_t) = (v.damp_f.part(r.clone()), v.damp_t.part(r.clone()));
        row_f.fill(DVec3::ZERO);
        row_t.fill(DVec3::ZERO);
        let (prm, list, radius, inv_m) = (&self.params, &self.list, &self.p.radius, &self.inv_mass);
        for &k in hits {
            let k = k as usize;
            let (i, j) = (list.owner[k] as usize, list.nbr[k] as usize);
            let fl = flags[k];
            let o = if self.damping.damps(fl) {
                let s = &slots[k];
                // The force pass's geometry (`pair_output`): the same positions.
                let kin =
                    laws::pair_motion(geometry[k], (vel[i], vel[j]), (omega[i], omega[j]), (radius[i], radius[j]));
                let m = laws::split_mass(count[i], inv_m[i], count[j], inv_m[j]);
                let c = laws::damping_coefficients(prm, &s.c, &kin, fl & BOND != 0);
                let spring = -c.kt * s.xi;
                let decays = v.damp_decays.part(k..k + 1)[0].of(dt, m, c, kin.delta < 0.0);
                let imp = laws::pair_damping_from(prm, dt, &kin, m, c, decays, spring);
                SlotOut { f: -imp.jn * kin.n + imp.jt, tq: kin.n.cross(imp.jt) }
            } else {
                SlotOut::default()
            };
            v.out.part(k..k + 1)[0] = o;
            row_f[i - r.start] += o.f;
            row_t[i - r.start] += o.tq;
        }
    }

    /// Per particle of `r`: its row's impulses, the reverse sides (in slot order: by every
    /// thread's `hits` in thread order, or every reverse slot, as the force gather), its
    /// walls' impulses, then the velocity change; one sweep of `dt`. With a ledger, the
    /// kinetic energy the step's sweeps took from the particle in the drum's turning frame
    /// (`first`: this is the step's first sweep).
    pub(super) unsafe fn damp_gather(&self, v: View, r: Range<usize>, hits: &[Hits], dt: f64, first: bool) {
        let n = r.len();
        let (f_sum, t_sum) = (&mut v.damp_f.part(r.clone())[..n], &mut v.damp_t.part(r.clone())[..n]);
        let out = v.out.all();
        if self.gather_by_hits {
            for h in hits {
                for &k in h.read().unwrap().iter() {
                    let j = (self.list.nbr[k as usize] as usize).wrapping_sub(r.start);
                    if j < n {
                        let o = &out[k as usize];
                        f_sum[j] -= o.f;
                        t_sum[j] += o.tq;
                    }
                }
            }
        } else {
            for (k, i) in r.clone().enumerate() {
                for &s in self.list.reverse(i) {
                    let o = &out[s as usize];
                    f_sum[k] -= o.f;
                    t_sum[k] += o.tq;
                }
            }
        }
        let prm = &self.params;
        let drum = self.drum.as_ref();
        let (pos, radius) = (&v.pos.part(r.clone())[..n], &self.p.radius[r.clone()][..n]);
        let (vel, omega) = (&mut v.vel.part(r.clone())[..n], &mut v.omega.part(r.clone())[..n]);
        let (inv_m, inv_i) = (&self.inv_mass[r.clone()][..n], &self.inv_inertia[r.clone()][..n]);
        let (hist, walls, count) =
            (v.wall_hist.part(r.clone()), v.damp_walls.part(r.clone()), v.damp_count.part(r.clone()));
        let wall_decays = v.damp_wall_decays.part(r.clone());
        let mut removed = self.ledger.is_some().then(|| v.damp_removed.part(r.clone()));
        for k in 0..n {
            let mut f = f_sum[k];
            let mut t = radius[k] * t_sum[k];
            if let (Some(d), true) = (drum, hist[k].n != 0 && self.damping.contacts) {
                let m = laws::split_mass(count[k], inv_m[k], 0, 0.0);
                let state = (pos[k], vel[k], omega[k], radius[k]);
                let wall = (&self.wall_c[r.start + k], &walls[k], &hist[k]);
                let (wf, wt) = wall_damping(d, prm, dt, state, m, wall, &mut wall_decays[k]);
                f += wf;
                t += wt;
            }
            let (v0, w0) = (vel[k], omega[k]);
            vel[k] += inv_m[k] * f;
            omega[k] += inv_i[k] * t;
            if let Some(removed) = removed.as_mut() {
                let de = self.kinetic_removed(pos[k], (v0, w0), (vel[k], omega[k]), inv_m[k], inv_i[k]);
                removed[k] = if first { de } else { removed[k] + de };
            }
        }
    }
}

/// The impulses of a particle's wall contacts (its constants against a wall, their normals
/// and gaps `geo` from the force pass, their springs in `hist`), with its state (position,
/// velocity, spin, radius) at the full step and its split mass `m`: force-like and torque
/// impulses.
/// `decay`: the particle's kept decays (one for all its walls: they depend on the mass
/// and the coefficient alone, the same for each wall).
#[allow(clippy::too_many_arguments)]
fn wall_damping(
    d: &Drum,
    prm: &LawParams,
    dt: f64,
    (x, v, w, radius): (DVec3, DVec3, DVec3, f64),
    m: f64,
    (wc, geo, hist): (&PairConstants, &WallGeometry, &WallHistory),
    decay: &mut Decay,
) -> (DVec3, DVec3) {
    let (mut f, mut t) = (DVec3::ZERO, DVec3::ZERO);
    for (&(n, delta), xi) in geo.iter().zip(&hist.xi).take(hist.n as usize) {
        let lever = radius * n;
        let u = (v + w.cross(lever)) - d.wall_velocity(x + lever);
        let vn = u.dot(n);
        let kin = laws::PairKinematics { n, delta, vn, ut: u - vn * n };
        let c = laws::damping_coefficients(prm, wc, &kin, false);
        let decays = decay.of(dt, m, c, delta < 0.0);
        let imp = laws::pair_damping_from(prm, dt, &kin, m, c, decays, -c.kt * *xi);
        f += -imp.jn * n + imp.jt;
        t += lever.cross(imp.jt);
    }
    (f, t)
}

impl CpuEngine {
    /// Kinetic energy (J) a velocity change from `old` to `new` took from a particle, in the
    /// drum's turning frame (so that a wall's drag, which does work in the lab, counts as
    /// what it is there: the update of a contact with the wall).
    fn kinetic_removed(&self, x: DVec3, old: (DVec3, DVec3), new: (DVec3, DVec3), inv_m: f64, inv_i: f64) -> f64 {
        let (vf, wf) = match &self.drum {
            Some(d) => (d.wall_velocity(x), DVec3::new(0.0, d.omega, 0.0)),
            None => (DVec3::ZERO, DVec3::ZERO),
        };
        let ke = |(v, w): (DVec3, DVec3)| 0.5 * ((v - vf).length_squared() / inv_m + (w - wf).length_squared() / inv_i);
        ke(old) - ke(new)
    }

    /// Thread 0, between steps: the last step's removed energies into the ledger, summed in
    /// particle order (the same bits whatever the thread count).
    pub(super) fn fold_ledger(&mut self) {
        if let Some(l) = &mut self.ledger {
            if self.damping.removed.is_empty() {
                return;
            }
            let step: f64 = self.damping.removed.iter().sum();
            l.least_in_a_step = if l.steps == 0 { step } else { l.least_in_a_step.min(step) };
            l.steps += 1;
            l.removed += step;
            l.steps_adding_energy += (step < 0.0) as u64;
        }
    }
}
