//! The phase kernels of a step, each over its own range of particles (or of their
//! rows), reading shared arrays through the `View`; callers uphold its barrier protocol.
//! The names are the GPU's (docs/gpu.md): `kick_drift`, `bond_update` and `bond_count`
//! (the GPU's `bond_update` does both), `pair_forces` and `gather` (together the GPU's
//! `forces`), the last half kick inside `gather`.

use super::*;
use crate::model::drum::DrumPose;

impl CpuEngine {
    /// Half kick with the stored forces, then drift; stability checks (docs/model.md 7).
    pub(super) unsafe fn kick_drift(&self, v: View, r: Range<usize>) -> DriftReport {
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
    pub(super) unsafe fn bond_update(&self, v: View, r: Range<usize>) {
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
    pub(super) unsafe fn bond_count(&self, v: View, r: Range<usize>) {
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
    pub(super) unsafe fn pair_forces(&self, v: View, r: Range<usize>) {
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
    pub(super) unsafe fn gather(&self, v: View, r: Range<usize>, time: f64, kick: bool) {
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
