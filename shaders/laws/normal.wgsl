// The normal sub-model (src/model/laws/normal.rs): the elastic repulsion of an overlap
// and its stiffness there. Linear: the paper's spring kn (eq. 2); hertz: 4/3 E* sqrt(R* ov) ov.
const NORMAL_LINEAR: u32 = 0u;
const NORMAL_HERTZ: u32 = 1u;

// The pair's constant of the stiffness (PairConstants.kn): linear kn; hertz 4/3 E* sqrt(R*),
// the stiffness at overlap ov being kn sqrt(ov).
fn normal_stiffness_constant(law: LawParams, rstar: real) -> real {
    if (law.normal == NORMAL_HERTZ) {
        return 4.0 / 3.0 * law.e_star * sqrt(rstar);
    }
    return law.kn;
}

// The normal stiffness at this overlap (sq = sqrt(ov), where a sub-model needs it).
fn normal_stiffness(law: LawParams, c: PairConstants, sq: real) -> real {
    if (law.normal == NORMAL_HERTZ) {
        return c.kn * sq;
    }
    return c.kn;
}

// Paper eq. (2), docs/model.md 3, with the stiffness kn at this overlap and the applied
// dashpot gamma_n.
fn normal_contact_force(kn: real, gamma_n: real, delta: real, vn: real, clamp_normal: bool) -> real {
    let f = kn * (-delta) + gamma_n * vn;
    if (clamp_normal) {
        return max(f, 0.0);
    }
    return f;
}
