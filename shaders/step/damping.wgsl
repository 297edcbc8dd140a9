// ---- damp: the split treatment's damping update (docs/model.md 6, split) ----

// Whether a listed pair with flags `fl` (after this step's pair law) is damped by the
// split update: a contact where a dashpot acts, a bond where the liquid is viscous
// (src/engine/cpu/mod.rs `Damping::damps`).
fn damps(fl: u32) -> bool {
    if (VISCOUS != VISCOUS_SPLIT) {
        return false;
    }
    let contacts = damps_contacts(law_params());
    let bonds = WET && P.law.viscosity > 0.0;
    return ((fl & CONTACT) != 0u && contacts) || ((fl & BOND) != 0u && bonds);
}

struct Velocities {
    v: vec3<real>,
    w: vec3<real>,
}

// Particle p's velocity changes so far this step: the half of `damp_dv` this sweep
// starts from (zero at the first sweep).
fn damped_so_far(p: u32) -> Velocities {
    if (DAMP_FROM == 0u) {
        return Velocities(vec3<real>(0.0), vec3<real>(0.0));
    }
    let at = 4u * p + 2u * (DAMP_FROM - 1u);
    return Velocities(damp_dv[at].xyz, damp_dv[at + 1u].xyz);
}

// Where particle p's changes after this sweep go: the other half.
fn damp_half_after(p: u32) -> u32 {
    return 4u * p + select(0u, 2u, DAMP_FROM == 1u);
}

// Where the last sweep of a step left particle p's changes (`kick_drift`, `kick`).
fn damp_half_last(p: u32) -> u32 {
    return 4u * p + select(0u, 2u, SWEEPS % 2u == 0u);
}

// Particle p's full-step velocities: the stored half-step ones with the second half kick
// that `kick_drift` (or `kick`) applies later, as the same expression, and this step's
// earlier sweeps.
fn full_step(p: u32) -> Velocities {
    let half = real(0.5 * P.step.x);
    let v = vel[p];
    let w = omg[p];
    let d = damped_so_far(p);
    var u = Velocities(v.xyz + half * v.w * frc[p].xyz, w.xyz + half * w.w * trq[p].xyz);
    if (DAMP_FROM != 0u) {
        u = Velocities(u.v + d.v, u.w + d.w);
    }
    return u;
}

// One wall contact's impulse on particle i (its full-step velocities `u`), the wall's
// normal and gap as the force pass found them, `m` its split mass, `spring` its spring
// entry; adds the force-like impulse and the torque impulse to `acc`.
fn wall_damping(law: LawParams, c: PairConstants, u: Velocities, x: vec3<preal>, radius: real, n: vec3<real>,
                delta: real, m: real, spring: vec3<real>, acc: ForceTorque) -> ForceTorque {
    let lever = radius * n;
    let cp = vec3<real>(x) + lever;
    let omega = real(P.drum2.x);
    let vw = vec3<real>(omega * cp.z, 0.0, -omega * cp.x);
    let rel = (u.v + cross(u.w, lever)) - vw;
    let vn = dot(rel, n);
    let kin = PairKinematics(n, delta, rel - vn * n, vn);
    let sq = overlap_root(law, delta);
    let imp = pair_damping(law, c, law.dt / real(SWEEPS), kin, m, false, -tangential_stiffness(law, c, sq) * spring);
    return ForceTorque(acc.f + (-imp.jn * n + imp.jt), acc.t + cross(lever, imp.jt));
}

// Particle i's walls of this step (its spring entries, in the order the force pass wrote
// them), their gaps found again from the entry's wall index.
fn damp_walls(i: u32, law: LawParams, u: Velocities, m: real, acc: ForceTorque) -> ForceTorque {
    let p = pos[i];
    let x = p.xyz;
    let d = DrumShape(P.drum.x, P.drum.y, P.drum.z, P.drum.w);
    let nf = u32(facet_count(d));
    let turn_at = P.ens.z;
    let pr = props[i];
    let c = wall_constants(law, pr.x, real(p.w), pr.z, pr.w);
    var out = acc;
    for (var q = 0u; q < WALL_SLOTS; q++) {
        let h = wall_hist[i * WALL_SLOTS + q];
        if (h.w == NO_WALL) {
            break;
        }
        let wall = u32(h.w);
        var n = vec3<real>(0.0, 1.0, 0.0);
        var delta = real(d.half_len - x.y - p.w);
        if (MESH) {
            // The force pass found this patch at these positions: it finds it again.
            let rot = turn[turn_at + clock[0]];
            let g = mesh_patch_gap(to_drum(x, rot), p.w, wall);
            n = vec3<real>(to_lab(g.n, rot));
            delta = real(g.delta);
        } else if (wall < nf) {
            let g = facet_gap(d, x, p.w, wall, turn[turn_at + clock[0]], turn_at + TURN_FACETS);
            n = vec3<real>(g.n);
            delta = real(g.delta);
        } else if (wall == nf + 1u) {
            n = vec3<real>(0.0, -1.0, 0.0);
            delta = real(d.half_len + x.y - p.w);
        }
        out = wall_damping(law, c, u, x, real(p.w), n, delta, m, h.xyz, out);
    }
    return out;
}

// One sweep of `dt / SWEEPS`, per particle, after every particle's forces (or the sweep
// before): the impulses of its damped pairs (its full row, each pair computed from both
// ends' velocities, so the two ends get exactly opposite impulses) and walls, with the
// split masses of the counts `forces` left in frc.w; the velocity changes so far go to
// the other half of `damp_dv`, which the next `kick_drift` (or `kick`) adds after the
// second half kick, as the CPU's `damp_gather` sweeps.
@compute @workgroup_size(WG)
fn damp(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (!enter_stepping(i)) {
        return;
    }
    let law = law_params();
    let ni = u32(frc[i].w);
    var acc = ForceTorque(vec3<real>(0.0), vec3<real>(0.0));
    if (ni > 0u) {
        let pi = pos[i];
        let ui = full_step(i);
        let ri = real(pi.w);
        let inv_mi = vel[i].w;
        let base = row_base(i);
        for (var k = 0u; k < nbr_count[i]; k++) {
            let fl = nbr[base + k];
            if (!damps(fl)) {
                continue;
            }
            let j = fl & JMASK;
            let pj = pos[j];
            let uj = full_step(j);
            let rj = real(pj.w);
            let dd = pj.xyz - pi.xyz;
            let dist = length(dd);
            let kin = contact_kinematics(vec3<real>(dd / dist), real(dist - pi.w - pj.w), ui.v, uj.v, ui.w, uj.w, ri, rj);
            let m = split_mass(ni, inv_mi, u32(frc[j].w), vel[j].w);
            let c = pair_constants(law, props[i].x, props[j].x, ri, rj);
            let spring = -tangential_stiffness(law, c, overlap_root(law, kin.delta)) * hist[base + k].xyz;
            let imp = pair_damping(law, c, law.dt / real(SWEEPS), kin, m, (fl & BOND) != 0u, spring);
            acc.f += -imp.jn * kin.n + imp.jt;
            acc.t += cross(kin.n, imp.jt);
        }
        acc.t = ri * acc.t;
        if (DRUM && damps_contacts(law)) {
            acc = damp_walls(i, law, ui, split_mass(ni, inv_mi, 0u, 0.0), acc);
        }
    }
    let before = damped_so_far(i);
    let at = damp_half_after(i);
    damp_dv[at] = vec4<real>(before.v + vel[i].w * acc.f, 0.0);
    damp_dv[at + 1u] = vec4<real>(before.w + omg[i].w * acc.t, 0.0);
}
