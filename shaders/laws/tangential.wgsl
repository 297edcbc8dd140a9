// The tangential sub-model (src/model/laws/tangential.rs): the spring-dashpot with the
// Coulomb limit (paper eq. 3). Linear: kt and gamma_t; mindlin: k_t = 8 G* a with the
// restitution's dashpot.
const TANGENTIAL_LINEAR: u32 = 0u;
const TANGENTIAL_MINDLIN: u32 = 1u;

// The pair's tangential constants (kt, gt): linear kt and the applied gamma_t (at
// m_t = 2/7 meff); mindlin 8 G* sqrt(R*) and beta sqrt(8 G* sqrt(R*) meff).
fn tangential_constants(law: LawParams, meff: real, rstar: real) -> vec2<real> {
    if (law.tangential == TANGENTIAL_MINDLIN) {
        let st = tangential_stiffness_constant(law, rstar);
        var gt: real = 0.0;
        if (law.damping == DAMPING_RESTITUTION) {
            gt = law.beta * sqrt(st * meff);
        }
        return vec2<real>(st, gt);
    }
    return vec2<real>(law.kt, effective_damping(law.gamma_t, 2.0 / 7.0 * meff, law.dt, law.viscous));
}

// The pair's tangential stiffness constant (tangential_constants' first).
fn tangential_stiffness_constant(law: LawParams, rstar: real) -> real {
    if (law.tangential == TANGENTIAL_MINDLIN) {
        return 8.0 * law.g_star * sqrt(rstar);
    }
    return law.kt;
}

// The tangential stiffness at this overlap (sq = sqrt(ov)).
fn tangential_stiffness(law: LawParams, c: PairConstants, sq: real) -> real {
    if (law.tangential == TANGENTIAL_MINDLIN) {
        return c.kt * sq;
    }
    return c.kt;
}

// The physical tangential dashpot at this overlap.
fn tangential_damping_physical(law: LawParams, c: PairConstants, sq: real) -> real {
    if (law.tangential == TANGENTIAL_MINDLIN) {
        return c.gt * sqrt(sq);
    }
    return law.gamma_t;
}

// The tangential dashpot as the force pass applies it.
fn tangential_damping_applied(law: LawParams, c: PairConstants, sq: real) -> real {
    if (law.tangential == TANGENTIAL_MINDLIN) {
        return effective_damping(tangential_damping_physical(law, c, sq), 2.0 / 7.0 * c.meff, law.dt, law.viscous);
    }
    return c.gt;
}

struct Tangential {
    ft: vec3<real>,
    xi: vec3<real>,
}

// Paper eq. (3), docs/model.md 3: spring increment, rotation into the tangent plane keeping
// its length, trial force, Coulomb limit with the section-3 normal force only; after a
// slip the spring holds at most the limit.
fn tangential_force(xi: vec3<real>, ut: vec3<real>, n: vec3<real>, dt: real, kt: real, gamma_t: real, mu: real,
                    fn_contact: real) -> Tangential {
    var s = xi + ut * dt;
    let len = length(s);
    s = s - dot(s, n) * n;
    let len_new = length(s);
    if (len_new > 0.0) {
        s = s * (len / len_new);
    }
    let trial = -kt * s - gamma_t * ut;
    let limit = mu * max(fn_contact, 0.0);
    let t2 = dot(trial, trial);
    if (t2 > limit * limit) {
        let ft = trial * (limit / sqrt(t2));
        if (kt <= 0.0) {
            return Tangential(ft, vec3<real>(0.0));
        }
        // The slip reset, then the clip at the Coulomb limit (docs/model.md 3, revised): the
        // reset alone can stretch the spring where the dashpot dominates the trial force.
        var slip = -(ft + gamma_t * ut) / kt;
        let cap = limit / kt;
        let l2 = dot(slip, slip);
        if (l2 > cap * cap) {
            slip = slip * (cap / sqrt(l2));
        }
        return Tangential(ft, slip);
    }
    return Tangential(trial, s);
}
