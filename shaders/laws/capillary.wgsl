// The capillary sub-model (src/model/laws/capillary.rs), docs/model.md 4: the bridge's
// attraction to Lian's rupture distance. Richefeu: the paper's exp(-delta/lambda);
// willett: -kappa R / (1 + 1.05 s + 2.5 s^2), s = delta sqrt(R/V_b).
const CAPILLARY_RICHEFEU: u32 = 0u;
const CAPILLARY_WILLETT: u32 = 1u;

// Paper eq. (7), docs/model.md 4.
fn rupture_distance(contact_angle: real, vb: real) -> real {
    return (1.0 + 0.5 * contact_angle) * r_cbrt(vb);
}

// Paper eq. (6), docs/model.md 4.
fn capillary_lambda(lambda_c: real, ratio: real, vb: real, rh: real) -> real {
    return lambda_c * sqrt(vb / (ratio * rh));
}

struct Bridge {
    d_rupt: real,
    lambda: real,
}

// A bond's bridge at volume vb: its rupture distance and its law's decay length (Willett's:
// sqrt(V_b/Rh)).
fn bridge_of(law: LawParams, rmin: real, rmax: real, vb: real) -> Bridge {
    let rh = 2.0 * rmin * rmax / (rmin + rmax);
    var lambda = sqrt(vb / rh);
    if (law.capillary == CAPILLARY_RICHEFEU) {
        lambda = capillary_lambda(law.lambda_c, rmax / rmin, vb, rh);
    }
    return Bridge(rupture_distance(law.theta, vb), lambda);
}

// The radius the law scales with: Richefeu's sqrt(R_i R_j), Willett's 2 R_i R_j/(R_i + R_j).
fn bridge_radius(law: LawParams, rg: real, ri: real, rj: real) -> real {
    if (law.capillary == CAPILLARY_WILLETT) {
        return 2.0 * ri * rj / (ri + rj);
    }
    return rg;
}

// Paper eqs. (4)-(5), docs/model.md 4 (negative = attractive).
fn capillary_force(kappa: real, rg: real, delta: real, lambda: real, d_rupt: real) -> real {
    if (delta < 0.0) {
        return -kappa * rg;
    }
    if (delta <= d_rupt) {
        return -kappa * rg * r_exp(-delta / lambda);

    }
    return 0.0;
}

// Willett et al. 2000's closed form (negative = attractive).
fn willett_force(kappa: real, r: real, delta: real, lambda: real, d_rupt: real) -> real {
    if (delta < 0.0) {
        return -kappa * r;
    }
    if (delta <= d_rupt) {
        let s = delta / lambda;
        return -kappa * r / (1.0 + 1.05 * s + 2.5 * s * s);
    }
    return 0.0;
}

// The bond's capillary force under the scene's law.
fn bridge_force(law: LawParams, radius: real, delta: real, b: Bridge) -> real {
    if (law.capillary == CAPILLARY_WILLETT) {
        return willett_force(law.kappa, radius, delta, b.lambda, b.d_rupt);
    }
    return capillary_force(law.kappa, radius, delta, b.lambda, b.d_rupt);
}
