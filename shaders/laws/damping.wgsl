// The damping sub-model (src/model/laws/damping.rs): a contact's normal dashpot (the
// paper's constant gamma_n, or the restitution's 2 sqrt(5/6) beta sqrt(2 E* a m*)), how a
// viscous treatment applies a coefficient, and the split treatment's update of a pair.
const DAMPING_DASHPOT: u32 = 0u;
const DAMPING_RESTITUTION: u32 = 1u;

// docs/model.md 6's viscous treatments (src/model/laws.rs `Viscous`).
const VISCOUS_EXPONENTIAL: u32 = 0u;
const VISCOUS_EXPLICIT: u32 = 1u;
const VISCOUS_SPLIT: u32 = 2u;

// docs/model.md 6: the applied damping coefficient; exponential is the default treatment,
// split applies none here (pair_damping does, after the forces).
// 1 - exp(-x) from the prelude's one_minus_exp_neg (WGSL has no expm1).
fn effective_damping(c: real, m: real, dt: real, viscous: u32) -> real {
    if (viscous == VISCOUS_EXPLICIT) {
        return c;
    }
    if (viscous == VISCOUS_SPLIT || c <= 0.0) {
        return 0.0;
    }
    return (m / dt) * one_minus_exp_neg(c * dt / m);
}

// The pair's constant of its normal dashpot (PairConstants.gn): the applied gamma_n, or the
// restitution's beta sqrt(2 E* sqrt(R*) meff), gamma_n being gn ov^(1/4).
fn normal_damping_constant(law: LawParams, meff: real, rstar: real) -> real {
    if (law.damping == DAMPING_RESTITUTION) {
        return law.beta * sqrt(2.0 * law.e_star * sqrt(rstar) * meff);
    }
    return effective_damping(law.gamma_n, meff, law.dt, law.viscous);
}

// The physical normal dashpot at this overlap (sq = sqrt(ov)).
fn normal_damping_physical(law: LawParams, c: PairConstants, sq: real) -> real {
    if (law.damping == DAMPING_RESTITUTION) {
        return c.gn * sqrt(sq);
    }
    return law.gamma_n;
}

// The normal dashpot as the force pass applies it at this overlap.
fn normal_damping_applied(law: LawParams, c: PairConstants, sq: real) -> real {
    if (law.damping == DAMPING_RESTITUTION) {
        return effective_damping(normal_damping_physical(law, c, sq), c.meff, law.dt, law.viscous);
    }
    return c.gn;
}

// Whether a contact is damped at all (laws.rs LawParams::damps_contacts).
fn damps_contacts(law: LawParams) -> bool {
    if (law.damping == DAMPING_RESTITUTION) {
        return law.beta > 0.0;
    }
    return law.gamma_n > 0.0 || law.gamma_t > 0.0;
}

// ---- the split treatment's damping update (src/model/laws.rs pair_damping, split_mass) ----

struct DampingImpulse {
    // normal impulse (> 0 repulsive: on i -jn n)
    jn: real,
    // tangential impulse on i
    jt: vec3<real>,
}

// docs/model.md 6, split: one pair's (or wall contact's) dissipative terms over `dt` as an
// exact update of its relative velocity (`kin` at full-step velocities, `m` the split
// effective mass), the tangential impulse within the Coulomb bound left by the spring.
fn pair_damping(law: LawParams, pc: PairConstants, dt: real, kin: PairKinematics, m: real, bonded: bool,
                spring: vec3<real>) -> DampingImpulse {
    let contact = kin.delta < 0.0;
    let sq = overlap_root(law, kin.delta);
    var c_dash: real = 0.0;
    if (contact) {
        c_dash = normal_damping_physical(law, pc, sq);
    }
    var c_lub: real = 0.0;
    if (bonded && law.viscosity > 0.0) {
        c_lub = lubrication_coefficient(pc.rg, law.viscosity, kin.delta, law.delta0);
    }
    let c = c_dash + c_lub;
    var out = DampingImpulse(0.0, vec3<real>(0.0));
    if (c > 0.0) {
        out.jn = (m * kin.vn) * one_minus_exp_neg(c * dt / m);
    }
    if (!contact) {
        return out;
    }
    let fel = normal_stiffness(law, pc, sq) * (-kin.delta) * dt;
    var jn_dash: real = 0.0;
    if (c > 0.0) {
        jn_dash = out.jn * (c_dash / c);
    }
    if (law.clamp_normal && fel + jn_dash < 0.0) {
        out.jn -= fel + jn_dash;
        jn_dash = -fel;
    }
    let gt = tangential_damping_physical(law, pc, sq);
    if (gt > 0.0) {
        let mt = 2.0 / 7.0 * m;
        let jt = -(mt * one_minus_exp_neg(gt * dt / mt)) * kin.ut;
        out.jt = jt * coulomb_share(spring * dt, jt, law.mu * max(fel + jn_dash, 0.0));
    }
    return out;
}

// The largest s in [0, 1] with |a + s b| <= max(limit, |a|) (laws.rs coulomb_share): how
// much of the dashpot's impulse b the Coulomb limit leaves a spring's a.
fn coulomb_share(a_in: vec3<real>, b_in: vec3<real>, limit_in: real) -> real {
    // In units of the largest term: impulses of 1e-14 N s square below f32's range.
    let ma = abs(a_in);
    let mb = abs(b_in);
    let r = max(max(max(ma.x, ma.y), max(ma.z, mb.x)), max(max(mb.y, mb.z), limit_in));
    if (r <= 0.0) {
        return 1.0;
    }
    let a = a_in / r;
    let b = b_in / r;
    let limit = limit_in / r;
    let l2 = max(limit * limit, dot(a, a));
    let sum = a + b;
    if (dot(sum, sum) <= l2) {
        return 1.0;
    }
    let bb = dot(b, b);
    let ab = dot(a, b);
    let aa = min(dot(a, a) - l2, 0.0);
    let disc = sqrt(ab * ab - bb * aa);
    var s: real;
    if (ab <= 0.0) {
        s = (disc - ab) / bb;
    } else {
        s = -aa / (ab + disc);
    }
    return clamp(s, 0.0, 1.0);
}

// docs/model.md 6, split: the pair's effective mass with each member lending 1/n of its
// mass to each of its n damped pairs (symmetric in i and j).
fn split_mass(ni: u32, inv_mi: real, nj: u32, inv_mj: real) -> real {
    return 1.0 / (real(ni) * inv_mi + real(nj) * inv_mj);
}
