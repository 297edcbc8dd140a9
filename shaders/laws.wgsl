// The force laws of docs/model.md in WGSL (f32), one function per function of
// src/physics.rs, with the same names and argument order; tests/gpu_laws.rs holds the two
// equal on random inputs. Sign convention (MODEL.md 2): a scalar normal force F > 0 is
// repulsive; the force on i is -F n, on j +F n, n pointing from i to j.

struct PairKinematics {
    n: vec3<f32>,
    delta: f32,
    ut: vec3<f32>,
    vn: f32,
}

// MODEL.md 2.
fn pair_kinematics(ri: vec3<f32>, rj: vec3<f32>, vi: vec3<f32>, vj: vec3<f32>, wi: vec3<f32>, wj: vec3<f32>,
                   radius_i: f32, radius_j: f32) -> PairKinematics {
    let d = rj - ri;
    let dist = length(d);
    let n = d / dist;
    let delta = dist - radius_i - radius_j;
    let u = (vi + cross(wi, radius_i * n)) - (vj + cross(wj, -radius_j * n));
    let vn = dot(u, n);
    return PairKinematics(n, delta, u - vn * n, vn);
}

// MODEL.md 2.
fn effective_mass(mi: f32, mj: f32) -> f32 {
    return mi * mj / (mi + mj);
}

// MODEL.md 6: the applied damping coefficient; `exponential` is the default treatment.
// 1 - exp(-x) by its series below x = 0.01 (WGSL has no expm1; the series' error there
// is x^3/24 relative, 4e-8).
fn effective_damping(c: f32, m: f32, dt: f32, exponential: bool) -> f32 {
    if (!exponential) {
        return c;
    }
    if (c <= 0.0) {
        return 0.0;
    }
    let x = c * dt / m;
    var one_minus_exp: f32;
    if (x < 0.01) {
        one_minus_exp = x * (1.0 - x * (0.5 - x / 6.0));
    } else {
        one_minus_exp = 1.0 - exp(-x);
    }
    return (m / dt) * one_minus_exp;
}

// Paper eq. (2), MODEL.md 3.
fn normal_contact_force(kn: f32, gamma_n: f32, delta: f32, vn: f32, clamp_normal: bool) -> f32 {
    let f = kn * (-delta) + gamma_n * vn;
    if (clamp_normal) {
        return max(f, 0.0);
    }
    return f;
}

struct Tangential {
    ft: vec3<f32>,
    xi: vec3<f32>,
}

// Paper eq. (3), MODEL.md 3: spring increment, rotation into the tangent plane keeping
// its length, trial force, Coulomb limit with the section-3 normal force only.
fn tangential_force(xi: vec3<f32>, ut: vec3<f32>, n: vec3<f32>, dt: f32, kt: f32, gamma_t: f32, mu: f32,
                    fn_contact: f32) -> Tangential {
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
        var slip = vec3<f32>(0.0);
        if (kt > 0.0) {
            slip = -(ft + gamma_t * ut) / kt;
        }
        return Tangential(ft, slip);
    }
    return Tangential(trial, s);
}

// Paper eq. (7), MODEL.md 4.
fn rupture_distance(contact_angle: f32, vb: f32) -> f32 {
    return (1.0 + 0.5 * contact_angle) * pow(vb, 1.0 / 3.0);
}

// Paper eq. (6), MODEL.md 4.
fn capillary_lambda(lambda_c: f32, ratio: f32, vb: f32, rh: f32) -> f32 {
    return lambda_c * sqrt(vb / (ratio * rh));
}

// Paper eqs. (4)-(5), MODEL.md 4 (negative = attractive).
fn capillary_force(kappa: f32, rg: f32, delta: f32, lambda: f32, d_rupt: f32) -> f32 {
    if (delta < 0.0) {
        return -kappa * rg;
    }
    if (delta <= d_rupt) {
        return -kappa * rg * exp(-delta / lambda);
    }
    return 0.0;
}

// Paper eqs. (8)-(10), MODEL.md 5: c_lub = F_v / v_n.
fn lubrication_coefficient(rg: f32, viscosity: f32, delta: f32, delta0: f32) -> f32 {
    return 1.5 * 3.14159265358979 * rg * rg * viscosity / (max(delta, 0.0) + delta0);
}

// MODEL.md 4.
fn bond_volume(li: f32, ni: u32, lj: f32, nj: u32) -> f32 {
    return li / f32(ni) + lj / f32(nj);
}
