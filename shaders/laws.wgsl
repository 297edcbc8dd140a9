// The force laws of docs/model.md in WGSL (in `real`: f32 or f64, from the prelude), one function per function of
// src/model/laws.rs, with the same names and argument order; tests/gpu_laws.rs holds the two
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
    return contact_kinematics(d / dist, dist - radius_i - radius_j, vi, vj, wi, wj, radius_i, radius_j);
}

// pair_kinematics from the normal and the gap, which the step takes from the positions
// in their own precision (`preal`).
fn contact_kinematics(n: vec3<real>, delta: real, vi: vec3<real>, vj: vec3<real>, wi: vec3<real>,
                      wj: vec3<real>, radius_i: real, radius_j: real) -> PairKinematics {
    let u = (vi + cross(wi, radius_i * n)) - (vj + cross(wj, -radius_j * n));
    let vn = dot(u, n);
    return PairKinematics(n, delta, u - vn * n, vn);
}

// docs/model.md 2.
fn effective_mass(mi: real, mj: real) -> real {
    return mi * mj / (mi + mj);
}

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

// ---- the laws combined (src/model/laws.rs: LawParams, PairConstants, Bridge, contact_force,
// pair_force), held equal by the same probe ----

struct LawParams {
    kn: real,
    kt: real,
    gamma_n: real,
    gamma_t: real,
    mu: real,
    // 2 pi gamma_s cos(theta)
    kappa: real,
    viscosity: real,
    delta0: real,
    dt: real,
    viscous: u32,
    clamp_normal: bool,
}

struct PairConstants {
    meff: real,
    gn: real,
    gt: real,
    rg: real,
}

struct Bridge {
    d_rupt: real,
    lambda: real,
}

struct Contact {
    fnc: real,
    ft: vec3<real>,
    xi: vec3<real>,
}

// docs/model.md 3 for one contact, between two particles or a particle and a wall.
fn contact_force(law: LawParams, n: vec3<real>, delta: real, ut: vec3<real>, vn: real, gn: real, gt: real,
                 xi: vec3<real>) -> Contact {
    let fnc = normal_contact_force(law.kn, gn, delta, vn, law.clamp_normal);
    let t = tangential_force(xi, ut, n, law.dt, law.kt, gt, law.mu, fnc);
    return Contact(fnc, t.ft, t.xi);
}

struct PairForce {
    f_normal: real,
    ft: vec3<real>,
    xi: vec3<real>,
    contact: bool,
}

// docs/model.md 3-6 combined for a listed pair (`bonded`: it holds a bridge): the contact
// while the spheres overlap; with a bridge the capillary force and the lubrication, whose
// exponential saturation applies to its sum with the dashpot (section 6); under the
// split treatment the dashpots and the lubrication are pair_damping's.
fn pair_force(law: LawParams, kin: PairKinematics, c: PairConstants, bonded: bool, bridge: Bridge,
              xi: vec3<real>) -> PairForce {
    var c_lub: real = 0.0;
    if (bonded && law.viscosity > 0.0 && law.viscous != VISCOUS_SPLIT) {
        c_lub = lubrication_coefficient(c.rg, law.viscosity, kin.delta, law.delta0);
    }
    var c_lub_eff: real = 0.0;
    var out = PairForce(0.0, vec3<real>(0.0), vec3<real>(0.0), false);
    if (kin.delta < 0.0) {
        var gn = c.gn;
        if (c_lub > 0.0 && law.viscous == VISCOUS_EXPONENTIAL) {
            let sum = law.gamma_n + c_lub;
            let ce = effective_damping(sum, c.meff, law.dt, VISCOUS_EXPONENTIAL);
            c_lub_eff = ce * c_lub / sum;
            gn = ce * law.gamma_n / sum;
        } else {
            c_lub_eff = c_lub;
        }
        let k = contact_force(law, kin.n, kin.delta, kin.ut, kin.vn, gn, c.gt, xi);
        out.ft = k.ft;
        out.xi = k.xi;
        out.contact = true;
        out.f_normal += k.fnc;
    } else if (c_lub > 0.0) {
        c_lub_eff = effective_damping(c_lub, c.meff, law.dt, law.viscous);
    }
    if (bonded) {
        out.f_normal += capillary_force(law.kappa, c.rg, kin.delta, bridge.lambda, bridge.d_rupt);
        out.f_normal += c_lub_eff * kin.vn;
    }
    return out;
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
fn pair_damping(law: LawParams, dt: real, kin: PairKinematics, m: real, bonded: bool, rg: real,
                spring: vec3<real>) -> DampingImpulse {
    let contact = kin.delta < 0.0;
    var c_dash: real = 0.0;
    if (contact) {
        c_dash = law.gamma_n;
    }
    var c_lub: real = 0.0;
    if (bonded && law.viscosity > 0.0) {
        c_lub = lubrication_coefficient(rg, law.viscosity, kin.delta, law.delta0);
    }
    let c = c_dash + c_lub;
    var out = DampingImpulse(0.0, vec3<real>(0.0));
    if (c > 0.0) {
        out.jn = (m * kin.vn) * one_minus_exp_neg(c * dt / m);
    }
    if (!contact) {
        return out;
    }
    let fel = law.kn * (-kin.delta) * dt;
    var jn_dash: real = 0.0;
    if (c > 0.0) {
        jn_dash = out.jn * (c_dash / c);
    }
    if (law.clamp_normal && fel + jn_dash < 0.0) {
        out.jn -= fel + jn_dash;
        jn_dash = -fel;
    }
    if (law.gamma_t > 0.0) {
        let mt = 2.0 / 7.0 * m;
        let jt = -(mt * one_minus_exp_neg(law.gamma_t * dt / mt)) * kin.ut;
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
