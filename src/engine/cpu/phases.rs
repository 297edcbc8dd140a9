//! The phase kernels of a step, each over its own range of particles (or of their
//! rows), reading shared arrays through the `View`; callers uphold its barrier protocol.
//! The names are the GPU's (docs/gpu.md): `kick_drift`, `bond_update` and `bond_count`
//! (the GPU's `bond_update` does both), `pair_forces` and `gather` (together the GPU's
//! `forces`), the last half kick inside `gather`.

use super::*;
use crate::model::drum::DrumPose;
use crate::model::lanes::{self, Lane, LaneIn};
use crate::model::laws::real::V3;

impl CpuEngine {
    /// Half kick with the stored forces, then drift; stability checks (docs/model.md 7).
    pub(super) unsafe fn kick_drift(&self, v: View, r: Range<usize>) -> DriftReport {
        let dt = self.params.dt;
        let half = 0.5 * dt;
        let (pos, vel, omega) = (v.pos.part(r.clone()), v.vel.part(r.clone()), v.omega.part(r.clone()));
        let (force, torque) = (v.force.part(r.clone()), v.torque.part(r.clone()));
        // Per-particle arrays cut to the range, so that the loop runs without bounds checks.
        let (inv_m, inv_i) = (&self.inv_mass[r.clone()], &self.inv_inertia[r.clone()]);
        let (radius, ref_pos) = (&self.p.radius[r.clone()], &self.list.ref_pos[r.clone()]);
        let n = pos.len();
        let (vel, omega, force, torque) = (&mut vel[..n], &mut omega[..n], &force[..n], &torque[..n]);
        let (inv_m, inv_i, radius, ref_pos) = (&inv_m[..n], &inv_i[..n], &radius[..n], &ref_pos[..n]);
        let mut report: DriftReport = (u64::MAX, Moved::default());
        // Without a drum nothing escapes (no finite centre is beyond infinite bounds).
        let limits = self.drum.as_ref().map_or((f64::INFINITY, f64::INFINITY), Drum::escape_limits);
        for k in 0..n {
            let (x, u, w) = (&mut pos[k], &mut vel[k], &mut omega[k]);
            *u += half * inv_m[k] * force[k];
            *w += half * inv_i[k] * torque[k];
            let dx = dt * *u;
            *x += dx;
            // One finiteness test for the six components (a non-finite one makes the sum
            // so; a sum that overflows is sorted out below), the exact code only then.
            let sum = (x.x + x.y + x.z) + (w.x + w.y + w.z);
            let far = dx.length_squared() > radius[k] * radius[k];
            let out = Drum::beyond(*x, limits);
            if (!sum.is_finite() || far || out) && report.0 == u64::MAX {
                let code = if !(x.is_finite() && w.is_finite()) {
                    1
                } else if far {
                    2
                } else if out {
                    3
                } else {
                    0
                };
                if code != 0 {
                    report.0 = (((r.start + k) as u64) << 2) | code;
                }
            }
            report.1.add((*x - ref_pos[k]).length_squared());
        }
        report
    }

    /// docs/model.md 4 (a): form bonds at contact, break them beyond the rupture distance of
    /// their previous liquid; rows `r`. The two ends of every bond formed or broken are
    /// appended to `changed`, for `bond_recount`.
    pub(super) unsafe fn bond_update(&self, v: View, r: Range<usize>, changed: &mut Vec<u32>) -> (u64, u64) {
        let pos = v.pos.all();
        let radius = &self.p.radius;
        let list = &self.list;
        let base = list.start[r.start] as usize;
        let end = list.start[r.end] as usize;
        let (slots, flags) = (v.slots.part(base..end), v.flags.part(base..end));
        let (mut formed, mut ruptured) = (0, 0);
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
                        changed.extend([i as u32, j as u32]);
                        ruptured += 1;
                    }
                } else if delta <= 0.0 {
                    *fl |= BOND;
                    s.vb = 0.0;
                    changed.extend([i as u32, j as u32]);
                    formed += 1;
                }
            }
        }
        (formed, ruptured)
    }

    /// docs/model.md 4 (b): bonds per particle and their shares of its liquid, particles `r`.
    pub(super) unsafe fn bond_count(&self, v: View, r: Range<usize>) {
        for i in r {
            self.count_bonds(v, i);
        }
    }

    /// `bond_count` for the particles of `r` among the ends of the bonds formed or broken
    /// since the last count (`changed`, every thread's): the others' counts still hold.
    /// Integer counts, so the result is `bond_count`'s whatever the order.
    pub(super) unsafe fn bond_recount(&self, v: View, r: Range<usize>, changed: &[u32]) {
        for &i in changed {
            if r.contains(&(i as usize)) {
                self.count_bonds(v, i as usize);
            }
        }
    }

    /// Particle i's bonds (its row and reverse slots) and its liquid share.
    #[inline]
    unsafe fn count_bonds(&self, v: View, i: usize) {
        let (flags, list) = (v.flags.all(), &self.list);
        let mut c = 0;
        if self.p.wet[i] {
            for s in list.row(i) {
                c += (flags[s] & BOND != 0) as u32;
            }
            for &s in list.reverse(i) {
                c += (flags[s as usize] & BOND != 0) as u32;
            }
        }
        v.nbonds.part(i..i + 1)[0] = c;
        v.share.part(i..i + 1)[0] = laws::liquid_share(self.liquid[i], c);
    }

    /// Pair forces of rows `r` into their slots (docs/model.md 3-6), bond liquid (docs/model.md 4 c).
    ///
    /// `pair_scan` finds the pairs in contact or bonded. Where the gather (few pairs in
    /// contact) or the split damping update reads them as `hits` anyway, the scan only
    /// collects them and the law then runs for those alone (`hit_laws`: dry contacts four
    /// at a time in SIMD lanes, `pair_lanes`), then each row's sum (`hit_rows`); where
    /// most listed pairs are bonded (the all-wet drum) the law runs inside the scan,
    /// without the hits' round trip. The owner's side of each row is summed in row order,
    /// from +0, the same bits either way (the gather then adds only the reverse sides):
    /// `force`/`torque` are free between the drift's half kick and the gather, which
    /// completes them.
    pub(super) unsafe fn pair_forces(&self, v: View, r: Range<usize>, hits: &mut Vec<u32>) {
        v.force.part(r.clone()).fill(DVec3::ZERO);
        v.torque.part(r.clone()).fill(DVec3::ZERO);
        if self.params.rolls() {
            v.roll_sum.part(r.clone()).fill(DVec3::ZERO);
        }
        hits.clear();
        if self.split() {
            v.damp_count.part(r.clone()).fill(0);
        }
        if self.gather_by_hits || self.split() {
            // (Always this way under a rolling law: its torques are summed from the hits.)
            self.pair_scan(v, r.clone(), |_, _, k, _| hits.push(k as u32));
            self.hit_laws(&v, r.clone(), hits);
            self.hit_rows(&v, r, hits);
        } else {
            // Not split (that takes the hits), so no damped pairs to count.
            let (force, torque) = (v.force.part(r.clone()), v.torque.part(r.clone()));
            self.pair_scan(v, r.clone(), |i, j, k, fl| {
                let o = self.pair_contact(&v, i, j, k, fl);
                debug_assert!(i - r.start < force.len());
                *force.get_unchecked_mut(i - r.start) += o.f;
                *torque.get_unchecked_mut(i - r.start) += o.tq;
            });
        }
    }

    /// The law for every hit of rows `r`, into the slots: unbonded ones (dry contacts, of
    /// every law) four at a time through `pair_lanes`, the rest (bonds, and a batch's
    /// remainder) one by one. Each slot's law reads only its pair, so the order changes no
    /// bits.
    unsafe fn hit_laws(&self, v: &View, r: Range<usize>, hits: &[u32]) {
        let list = &self.list;
        let base = list.start[r.start] as usize;
        let flags = v.flags.part(base..list.start[r.end] as usize);
        let (owner, nbr) = (&list.owner[..], &list.nbr[..]);
        let one = |k: usize, fl: &mut u8| {
            let (i, j) = (*owner.get_unchecked(k) as usize, *nbr.get_unchecked(k) as usize);
            self.pair_contact(v, i, j, k, fl);
        };
        let (mut batch, mut nb) = ([0usize; 4], 0);
        for &k in hits {
            let k = k as usize;
            debug_assert!(k >= base && k - base < flags.len());
            let fl = flags.get_unchecked_mut(k - base);
            if *fl & BOND != 0 {
                one(k, fl);
                continue;
            }
            batch[nb] = k;
            nb += 1;
            if nb == 4 {
                self.pair_lanes(v, batch, base, flags);
                nb = 0;
            }
        }
        for &k in &batch[..nb] {
            one(k, flags.get_unchecked_mut(k - base));
        }
    }

    /// The owner's side of every hit of rows `r` added to its row's sums in hit (slot)
    /// order; under the split treatment, the damped ones counted.
    unsafe fn hit_rows(&self, v: &View, r: Range<usize>, hits: &[u32]) {
        let list = &self.list;
        let base = list.start[r.start] as usize;
        let flags = v.flags.part(base..list.start[r.end] as usize);
        let (out, owner) = (v.out.all(), &list.owner[..]);
        let (force, torque) = (v.force.part(r.clone()), v.torque.part(r.clone()));
        let split = self.split();
        // The counts exist under the split treatment alone.
        let count: &mut [u32] = if split { v.damp_count.part(r.clone()) } else { &mut [] };
        // The rolling torques exist under a rolling law alone (on the owner: -M).
        let rolls = self.params.rolls();
        let (roll_out, roll_sum): (&[DVec3], &mut [DVec3]) =
            if rolls { (v.roll_out.all(), v.roll_sum.part(r.clone())) } else { (&[], &mut []) };
        for &k in hits {
            let k = k as usize;
            let q = *owner.get_unchecked(k) as usize - r.start;
            let o = out.get_unchecked(k);
            *force.get_unchecked_mut(q) += o.f;
            *torque.get_unchecked_mut(q) += o.tq;
            if rolls {
                roll_sum[q] -= roll_out[k];
            }
            if split && self.damping.damps(*flags.get_unchecked(k - base)) {
                *count.get_unchecked_mut(q) += 1;
            }
        }
    }

    /// Every listed pair of rows `r`, in slot order: `hit(i, j, k, flag)` for those the
    /// law runs for (in contact, or bonded).
    ///
    /// Most listed pairs are apart (95 % in the dry drum): the scan costs them a
    /// distance test and a flag; an apart pair leaving contact has its spring deleted
    /// (docs/model.md 3) and its output zeroed, once (`pair_parted`, out of line). Rows
    /// and flags are walked as slices; `pos`/`radius` are indexed unchecked, as the list
    /// holds only particle indices (`NeighborList::assemble`).
    #[inline(always)]
    unsafe fn pair_scan(&self, v: View, r: Range<usize>, mut hit: impl FnMut(usize, usize, usize, &mut u8)) {
        let (pos, radius) = (v.pos.all(), &self.p.radius[..]);
        let list = &self.list;
        let base = list.start[r.start] as usize;
        let end = list.start[r.end] as usize;
        let flags = v.flags.part(base..end);
        for i in r {
            let (ri, rad_i) = (pos[i], radius[i]);
            let row = list.row(i);
            let (nbr, fl_row) = (&list.nbr[row.clone()], &mut flags[row.start - base..row.end - base]);
            debug_assert_eq!(nbr.len(), fl_row.len());
            for q in 0..nbr.len() {
                let (j, fl) = (*nbr.get_unchecked(q) as usize, fl_row.get_unchecked_mut(q));
                debug_assert!(j < pos.len());
                let rsum = rad_i + *radius.get_unchecked(j);
                let d2 = (*pos.get_unchecked(j) - ri).length_squared();
                if d2 >= rsum * rsum {
                    // Apart: a bond still acts; else one test for the many apart pairs
                    // with nothing to clear.
                    let state = *fl & (BOND | CONTACT | OUT_ZERO);
                    if state == OUT_ZERO {
                        continue;
                    }
                    if state & BOND == 0 {
                        self.pair_parted(&v, row.start + q, fl);
                        continue;
                    }
                }
                hit(i, j, row.start + q, fl);
            }
        }
    }

    /// The dry contact law for four slots (none bonded) at once, in AVX registers where
    /// the processor has them (`lanes::avx_detected`, kept per engine); the same bits.
    #[inline(never)]
    unsafe fn pair_lanes(&self, v: &View, ks: [usize; 4], base: usize, flags: &mut [u8]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            return self.pair_lanes_avx(v, ks, base, flags);
        }
        self.pair_lanes_in::<wide::f64x4>(v, ks, base, flags);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn pair_lanes_avx(&self, v: &View, ks: [usize; 4], base: usize, flags: &mut [u8]) {
        use crate::model::lanes::Avx;
        self.pair_lanes_in::<Avx>(v, ks, base, flags);
    }

    /// `pair_lanes` in lanes `F` (`lanes::dry_contact`); a lane whose
    /// spheres do not overlap after all (the scan's test is on squared distances) is
    /// redone alone.
    #[inline(always)]
    unsafe fn pair_lanes_in<F: Lane>(&self, v: &View, ks: [usize; 4], base: usize, flags: &mut [u8]) {
        let (pos, vel, omega, radius) = (v.pos.all(), v.vel.all(), v.omega.all(), &self.p.radius[..]);
        let (owner, nbr) = (&self.list.owner[..], &self.list.nbr[..]);
        let ii = ks.map(|k| *owner.get_unchecked(k) as usize);
        let jj = ks.map(|k| *nbr.get_unchecked(k) as usize);
        let slots = v.slots.all();
        // Gathered straight into the lanes: through `LaneIn::of`'s four `LanePair`s the
        // dry pairs took 64-72 ns a particle-step instead of 44-52 (the copies stayed).
        let r4 = |idx: [usize; 4]| F::from_array(idx.map(|i| *radius.get_unchecked(i)));
        let rolls = self.params.rolls();
        let a = LaneIn {
            pi: lanes::gather(|l| *pos.get_unchecked(ii[l])),
            pj: lanes::gather(|l| *pos.get_unchecked(jj[l])),
            vi: lanes::gather(|l| *vel.get_unchecked(ii[l])),
            vj: lanes::gather(|l| *vel.get_unchecked(jj[l])),
            wi: lanes::gather(|l| *omega.get_unchecked(ii[l])),
            wj: lanes::gather(|l| *omega.get_unchecked(jj[l])),
            ri: r4(ii),
            rj: r4(jj),
            xi: lanes::gather(|l| slots.get_unchecked(ks[l]).xi),
            c: lanes::gather_constants(&self.params, |l| slots.get_unchecked(ks[l]).c),
            roll: if rolls { lanes::gather(|l| slots.get_unchecked(ks[l]).roll) } else { V3::splat(0.0) },
        };
        // Called here, not passed in: through `Fn::call` the law was not inlined into the
        // AVX caller, and its intrinsics became calls (callgrind: 2.5x the instructions).
        let o = lanes::dry_contact::<F>(&self.params, &a);
        let delta = o.delta.to_array();
        for l in 0..4 {
            let (k, fl) = (ks[l], flags.get_unchecked_mut(ks[l] - base));
            if delta[l] >= 0.0 || delta[l].is_nan() {
                self.pair_contact(v, ii[l], jj[l], k, fl);
                continue;
            }
            *fl &= !OUT_ZERO;
            let s = &mut v.slots.part(k..k + 1)[0];
            s.xi = lanes::lane(&o.xi, l);
            if rolls {
                s.roll = lanes::lane(&o.roll, l);
                v.roll_out.part(k..k + 1)[0] = s.roll;
            }
            let out = SlotOut { f: lanes::lane(&o.f, l), tq: lanes::lane(&o.tq, l) };
            self.slot_out(v, k, fl, (lanes::lane(&o.n, l), delta[l]), true, out);
        }
    }

    /// A pair found apart and unbonded whose spring or output is not yet cleared.
    #[cold]
    #[inline(never)]
    unsafe fn pair_parted(&self, v: &View, k: usize, fl: &mut u8) {
        if *fl & CONTACT != 0 {
            let s = &mut v.slots.part(k..k + 1)[0];
            (s.xi, s.roll) = (DVec3::ZERO, DVec3::ZERO);
        }
        if *fl & OUT_ZERO == 0 {
            v.out.part(k..k + 1)[0] = SlotOut::default();
        }
        *fl = (*fl & !CONTACT) | OUT_ZERO;
    }

    /// The combined pair law for slot `k` (pair i, j in contact or bonded): its output,
    /// written to the slot and returned for the owner's row sum.
    #[inline(never)]
    unsafe fn pair_contact(&self, v: &View, i: usize, j: usize, k: usize, fl: &mut u8) -> SlotOut {
        let s = &mut v.slots.part(k..k + 1)[0];
        *fl &= !OUT_ZERO;
        // Two copies of the law, each compiled for its case (a dry contact has no
        // bridge to test for at every turn): the same operations, so the same bits.
        if *fl & BOND == 0 {
            return self.pair_output(v, (i, j, k), s, fl, None);
        }
        let (radius, share) = (&self.p.radius, v.share.all());
        // laws::bond_volume, from the shares bond_count keeps (the same bits).
        let vb = share[i] + share[j];
        if vb != s.vb || s.bridge.d_rupt == 0.0 {
            let prm = &self.params;
            let pr = laws::pair_radii(radius[i], radius[j]);
            s.vb = vb;
            s.bridge = laws::capillary::bridge(prm.capillary, (prm.theta, prm.lambda_c), &pr, vb);
        }
        let bridge = s.bridge;
        self.pair_output(v, (i, j, k), s, fl, Some(bridge))
    }

    /// The combined law for slot `k` (pair i, j) with `bridge` (None: a dry contact).
    #[inline(always)]
    unsafe fn pair_output(
        &self,
        v: &View,
        (i, j, k): (usize, usize, usize),
        s: &mut Slot,
        fl: &mut u8,
        bridge: Option<Bridge>,
    ) -> SlotOut {
        let (pos, vel, omega, radius) = (v.pos.all(), v.vel.all(), v.omega.all(), &self.p.radius);
        let kin = laws::pair_kinematics(pos[i], pos[j], vel[i], vel[j], omega[i], omega[j], radius[i], radius[j]);
        let h = laws::History { xi: s.xi, roll: s.roll };
        let pf = laws::pair_force(&self.params, &kin, &s.c, bridge, h, omega[i] - omega[j]);
        s.xi = pf.xi;
        if self.params.rolls() {
            s.roll = pf.roll;
            v.roll_out.part(k..k + 1)[0] = pf.roll;
        }
        let o = SlotOut { f: -pf.f_normal * kin.n + pf.ft, tq: kin.n.cross(pf.ft) };
        self.slot_out(v, k, fl, (kin.n, kin.delta), pf.contact, o);
        o
    }

    /// What slot `k`'s law writes besides its spring (`pair_output`, `pair_lanes`): the
    /// contact flag, the output, and under the split treatment the pair's geometry (the
    /// positions do not change before the damping sweeps, which read it).
    #[inline(always)]
    unsafe fn slot_out(&self, v: &View, k: usize, fl: &mut u8, geometry: (DVec3, f64), contact: bool, o: SlotOut) {
        if self.split() {
            v.damp_geometry.part(k..k + 1)[0] = geometry;
        }
        *fl = if contact { *fl | CONTACT } else { *fl & !CONTACT };
        v.out.part(k..k + 1)[0] = o;
    }

    /// Per particle of `r`: its weight, its row's sum from the pair pass, the reverse
    /// sides of its pairs, walls; with `kick`, the second half kick of velocity Verlet.
    ///
    /// The reverse sides come in slot order (`list.reverse`'s), a fixed order whatever
    /// the thread partition: from every reverse slot, or, where few listed pairs touch
    /// (`gather_by_hits`), from the slots the law ran for alone (`gather_hits`; `hits`
    /// are every thread's, in thread order).
    pub(super) unsafe fn gather(&self, v: View, r: Range<usize>, time: f64, kick: bool, hits: &[Hits]) {
        if self.split() {
            self.count_damped_reverse(v, r.clone(), hits);
        }
        if self.gather_by_hits {
            let n = r.len();
            let (force, torque) = (&mut v.force.part(r.clone())[..n], &mut v.torque.part(r.clone())[..n]);
            let (mass, gravity) = (&self.mass[r.clone()], self.params.gravity);
            let roll = self.params.rolls().then(|| (v.roll_out.all(), v.roll_sum.part(r.clone())));
            gather_hits(r.start, mass, gravity, &self.list.nbr, v.out.all(), hits, force, torque, roll);
            self.gather_each::<true>(v, r, time, kick);
        } else {
            self.gather_each::<false>(v, r, time, kick);
        }
    }

    /// `gather` per particle, after `gather_hits` (`HITS`) or with the weight and the
    /// reverse slots.
    #[inline(always)]
    unsafe fn gather_each<const HITS: bool>(&self, v: View, r: Range<usize>, time: f64, kick: bool) {
        let prm = &self.params;
        let half = 0.5 * prm.dt;
        let split = self.split();
        let drum = self.drum.as_ref();
        let walls = drum.map(|d| (d, d.pose(d.phase(time))));
        let (list, out) = (&self.list, v.out.all());

        let pos = v.pos.part(r.clone());
        let n = pos.len();
        let (vel, omega) = (&mut v.vel.part(r.clone())[..n], &mut v.omega.part(r.clone())[..n]);
        let (force, torque) = (&mut v.force.part(r.clone())[..n], &mut v.torque.part(r.clone())[..n]);
        let hist = &mut v.wall_hist.part(r.clone())[..n];
        // A mesh's kept triangles per particle (the built-in drum keeps none: a stand-in).
        let near = if v.wall_near.is_empty() { &mut [][..] } else { &mut v.wall_near.part(r.clone())[..n] };
        let mut none = NearCache::default();
        let (mass, radius) = (&self.mass[r.clone()][..n], &self.p.radius[r.clone()][..n]);
        let (inv_m, inv_i) = (&self.inv_mass[r.clone()][..n], &self.inv_inertia[r.clone()][..n]);
        // Under a rolling law the gather is by hits (`finish_install`), with the torques'
        // sums beside the others.
        let rolls = self.params.rolls();
        let roll_sum: &[DVec3] = if rolls { v.roll_sum.part(r.clone()) } else { &[] };
        for k in 0..n {
            let i = r.start + k;
            let (mut f, mut tq) = (force[k], torque[k]);
            if !HITS {
                f = mass[k] * prm.gravity + f;
                for &s in list.reverse(i) {
                    debug_assert!((s as usize) < out.len());
                    let o = out.get_unchecked(s as usize);
                    f -= o.f;
                    tq += o.tq;
                }
            }
            let mut t = radius[k] * tq;
            if HITS && rolls {
                t += roll_sum[k];
            }
            if let Some((d, pose)) = &walls {
                // Most spheres touch no wall and remember none: two distance tests.
                if hist[k].n != 0 || d.may_touch(pos[k], radius[k], pose) {
                    let mut geo = [(DVec3::ZERO, 0.0); WALL_SLOTS];
                    let state = (pos[k], vel[k], omega[k], radius[k]);
                    let kept = if near.is_empty() { &mut none } else { &mut near[k] };
                    let wall = (&self.wall_c[i], &mut hist[k], kept);
                    let (wf, wt) = wall_forces(d, pose, prm, state, wall, &mut geo);
                    if split && hist[k].n != 0 {
                        v.damp_walls.part(i..i + 1)[0] = geo;
                        v.damp_count.part(i..i + 1)[0] += hist[k].n as u32 * self.damping.contacts as u32;
                    }
                    f += wf;
                    t += wt;
                }
            }
            force[k] = f;
            torque[k] = t;
            if kick {
                vel[k] += half * inv_m[k] * f;
                omega[k] += half * inv_i[k] * t;
            }
        }
    }
}

/// The weights and the reverse sides of the pairs in contact onto the row sums
/// `force`/`torque` of the particles from `first` on: only the slots the law ran for,
/// from every thread's `hits` in thread order (threads' rows, and so their hits, ascend
/// in slots, so each particle sees `list.reverse`'s order; `nbr` is the list's second
/// members), and under a rolling law their torques onto `roll`'s sums (on j: `+M`). The
/// reverse slots left out hold `+0` (apart pairs), so the bits are those of
/// the walk over all of them: `x - 0 = x`, and a sum that starts at `+0` never becomes
/// `-0`, so `x + 0 = x` too.
#[allow(clippy::too_many_arguments)]
unsafe fn gather_hits(
    first: usize,
    mass: &[f64],
    gravity: DVec3,
    nbr: &[u32],
    out: &[SlotOut],
    hits: &[Hits],
    force: &mut [DVec3],
    torque: &mut [DVec3],
    mut roll: Option<(&[DVec3], &mut [DVec3])>,
) {
    for (f, &m) in force.iter_mut().zip(mass) {
        *f = m * gravity + *f;
    }
    for h in hits {
        for &k in h.read().unwrap().iter() {
            debug_assert!((k as usize) < nbr.len());
            let j = (*nbr.get_unchecked(k as usize) as usize).wrapping_sub(first);
            if j < force.len() {
                debug_assert!((k as usize) < out.len() && j < torque.len());
                let o = out.get_unchecked(k as usize);
                *force.get_unchecked_mut(j) -= o.f;
                *torque.get_unchecked_mut(j) += o.tq;
                if let Some((roll_out, roll_sum)) = roll.as_mut() {
                    roll_sum[j] += roll_out[k as usize];
                }
            }
        }
    }
}

/// docs/model.md 8: the contact laws of section 3 against every wall the sphere overlaps
/// (its constants against a wall `wc`), with the wall's velocity `Omega x r` at the contact
/// point and spin `Omega`.
#[inline(never)]
fn wall_forces(
    d: &Drum,
    pose: &DrumPose,
    prm: &LawParams,
    (r, v, w, radius): (DVec3, DVec3, DVec3, f64),
    (wc, hist, near): (&PairConstants, &mut WallHistory, &mut NearCache),
    geo: &mut WallGeometry,
) -> (DVec3, DVec3) {
    let mut c = [WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
    let m = d.contacts_kept(r, radius, pose, near, &mut c);
    if m == 0 {
        // The common case: no wall, nothing to remember (and no 100-byte copy).
        hist.n = 0;
        return (DVec3::ZERO, DVec3::ZERO);
    }
    let mut f = DVec3::ZERO;

    let mut t = DVec3::ZERO;
    let mut next = WallHistory::default();
    let wr = w - DVec3::new(0.0, d.omega, 0.0);
    for wcon in &c[..m.min(WALL_SLOTS)] {
        let lever = radius * wcon.n;
        let u = (v + w.cross(lever)) - d.wall_velocity(r + lever);
        let vn = u.dot(wcon.n);
        let kin = laws::PairKinematics { n: wcon.n, delta: wcon.delta, vn, ut: u - vn * wcon.n };
        let old = (0..hist.n as usize).find(|&q| hist.wall[q] == wcon.wall);
        let h = old.map_or(laws::History::default(), |q| laws::History { xi: hist.xi[q], roll: hist.roll[q] });
        let k = laws::wall_contact(prm, wc, &kin, h, wr);
        let ft = DVec3::from(k.ft);
        let q = next.n as usize;
        next.wall[q] = wcon.wall;
        next.xi[q] = k.xi.into();
        next.n += 1;
        geo[q] = (wcon.n, wcon.delta);
        f += -k.fnc * wcon.n + ft;
        t += lever.cross(ft);
        if prm.rolls() {
            next.roll[q] = k.roll.into();
            t -= DVec3::from(k.roll);
        }
    }
    *hist = next;
    (f, t)
}
