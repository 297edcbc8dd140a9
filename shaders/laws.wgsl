// The force laws of docs/model.md in WGSL (in `real`: f32 or f64, from the prelude), one function per function of
// src/physics.rs, with the same names and argument order; tests/gpu_laws.rs holds the two
// equal on random inputs. Sign convention (docs/model.md 2): a scalar normal force F > 0 is
// repulsive; the force on i is -F n, on j +F n, n pointing from i to j.

struct PairKinematics {
    n: vec3<real>,
    delta: real,
    ut: vec3<real>,
    vn: real,
}

// docs/model.md 2.
fn pair_kinematics(ri: vec3<real>, rj: vec3<real>, vi: vec3<real>, vj: vec3<real>, wi: vec3<real>, wj: vec3<real>,
                   radius_i: real, radius_j: real) -> PairKinematics {
    let d = rj - ri;
    let dist = length(d);
    let n = d / dist;
    let delta = dist - radius_i - radius_j;
    let u = (vi + cross(wi, radius_i * n)) - (vj + cross(wj, -radius_j * n));
    let vn = dot(u, n);
    return PairKinematics(n, delta, u - vn * n, vn);
}

// docs/model.md 2.
fn effective_mass(mi: real, mj: real) -> real {
    return mi * mj / (mi + mj);
}

// docs/model.md 6: the applied damping coefficient; `exponential` is the default treatment.
// 1 - exp(-x) from the prelude's one_minus_exp_neg (WGSL has no expm1).
fn effective_damping(c: real, m: real, dt: real, exponential: bool) -> real {
    if (!exponential) {
        return c;
    }
    if (c <= 0.0) {
        return 0.0;
    }
    return (m / dt) * one_minus_exp_neg(c * dt / m);
}

// Paper eq. (2), docs/model.md 3.
fn normal_contact_force(kn: real, gamma_n: real, delta: real, vn: real, clamp_normal: bool) -> real {
    let f = kn * (-delta) + gamma_n * vn;
    if (clamp_normal) {
        return max(f, 0.0);
    }
    return f;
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

// Paper eq. (7), docs/model.md 4.
fn rupture_distance(contact_angle: real, vb: real) -> real {
    return (1.0 + 0.5 * contact_angle) * r_cbrt(vb);
}

// Paper eq. (6), docs/model.md 4.
fn capillary_lambda(lambda_c: real, ratio: real, vb: real, rh: real) -> real {
    return lambda_c * sqrt(vb / (ratio * rh));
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

// Paper eqs. (8)-(10), docs/model.md 5: c_lub = F_v / v_n.
fn lubrication_coefficient(rg: real, viscosity: real, delta: real, delta0: real) -> real {
    return 1.5 * 3.14159265358979 * rg * rg * viscosity / (max(delta, 0.0) + delta0);
}

// docs/model.md 4.
fn bond_volume(li: real, ni: u32, lj: real, nj: u32) -> real {
    return li / real(ni) + lj / real(nj);
}
