// The force laws of docs/model.md in WGSL (in `real`: f32 or f64, from the prelude), combined
// once for pairs and walls from the sub-models of laws/*.wgsl (normal, damping, tangential,
// capillary, lubrication, rolling: one file each, twins of src/model/laws/'s), with the same names
// and argument order as src/model/laws/mod.rs; tests/gpu_laws.rs holds the two equal on
// random inputs. Which sub-model runs is a tag of LawParams, from the override constants
// NORMAL, DAMPING, TANGENTIAL, CAPILLARY, ROLLING, VISCOUS in the step (specialised away at pipeline
// creation) and from each case in the probe. Sign convention (docs/model.md 2): a scalar
// normal force F > 0 is repulsive; the force on i is -F n, on j +F n, n pointing from i to j.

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

// docs/model.md 4.
fn bond_volume(li: real, ni: u32, lj: real, nj: u32) -> real {
    return li / real(ni) + lj / real(nj);
}

// ---- the laws combined (src/model/laws/mod.rs: LawParams, PairConstants, contact,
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
    // contact angle (rad)
    theta: real,
    lambda_c: real,
    e_star: real,
    g_star: real,
    beta: real,
    normal: u32,
    damping: u32,
    tangential: u32,
    capillary: u32,
    rolling: u32,
    rolling_friction: real,
}

// The pair's constants (src/model/laws/mod.rs PairConstants): the effective mass, the
// normal and tangential stiffness and dashpot constants of the sub-models, sqrt(R_i R_j),
// the rolling radius R_i R_j/(R_i + R_j) and the capillary law's radius.
struct PairConstants {
    meff: real,
    gn: real,
    gt: real,
    rg: real,
    kn: real,
    kt: real,
    reff: real,
    rcap: real,
}

// The constants of a pair of masses mi, mj and radii ri, rj (laws::pair_constants).
fn pair_constants(law: LawParams, mi: real, mj: real, ri: real, rj: real) -> PairConstants {
    let meff = effective_mass(mi, mj);
    let rstar = ri * rj / (ri + rj);
    let rg = sqrt(ri * rj);
    let t = tangential_constants(law, meff, rstar);
    return PairConstants(meff, normal_damping_constant(law, meff, rstar), t.y, rg,
                         normal_stiffness_constant(law, rstar), t.x, rstar, bridge_radius(law, rg, ri, rj));
}

// A sphere's constants against a wall (laws::wall_constants), its dashpot constants given
// (the host's, per particle).
fn wall_constants(law: LawParams, m: real, r: real, gn: real, gt: real) -> PairConstants {
    return PairConstants(m, gn, gt, r, normal_stiffness_constant(law, r), tangential_stiffness_constant(law, r), r, 0.0);
}

// sqrt(ov) where a sub-model reads it (Hertz, Mindlin, the restitution), else 0.
fn overlap_root(law: LawParams, delta: real) -> real {
    if (law.normal == NORMAL_HERTZ || law.tangential == TANGENTIAL_MINDLIN || law.damping == DAMPING_RESTITUTION) {
        return sqrt(max(-delta, 0.0));
    }
    return 0.0;
}

// A contact's history between steps: the tangential spring and the rolling torque.
struct History {
    xi: vec3<real>,
    roll: vec3<real>,
}

struct Contact {
    fnc: real,
    ft: vec3<real>,
    xi: vec3<real>,
    // the rolling torque M (on i -M; zero without a rolling law)
    roll: vec3<real>,
}

// docs/model.md 3 for one contact, between two particles or a particle and a wall: the
// normal sub-model's force with the applied normal dashpot gn, the tangential
// spring-dashpot with the Coulomb limit from it (sq: the overlap's root, overlap_root),
// the rolling torque from the relative spin wr.
fn contact(law: LawParams, c: PairConstants, n: vec3<real>, delta: real, ut: vec3<real>, vn: real, gn: real,
           sq: real, h: History, wr: vec3<real>) -> Contact {
    let kn = normal_stiffness(law, c, sq);
    let fnc = normal_contact_force(kn, gn, delta, vn, law.clamp_normal);
    let t = tangential_force(h.xi, ut, n, law.dt, tangential_stiffness(law, c, sq),
                             tangential_damping_applied(law, c, sq), law.mu, fnc);
    var roll = vec3<real>(0.0);
    if (law.rolling == ROLLING_EPSD) {
        roll = rolling_torque(law, kn, fnc, c.reff, wr, n, h.roll);
    }
    return Contact(fnc, t.ft, t.xi, roll);
}

struct PairForce {
    f_normal: real,
    ft: vec3<real>,
    xi: vec3<real>,
    roll: vec3<real>,
    contact: bool,
}

// docs/model.md 3-6 combined for a listed pair (`bonded`: it holds a bridge): the contact
// while the spheres overlap; with a bridge the capillary force and the lubrication, whose
// exponential saturation applies to its sum with the dashpot (section 6); under the
// split treatment the dashpots and the lubrication are pair_damping's.
fn pair_force(law: LawParams, kin: PairKinematics, c: PairConstants, bonded: bool, bridge: Bridge,
              h: History, wr: vec3<real>) -> PairForce {
    var c_lub: real = 0.0;
    if (bonded && law.viscosity > 0.0 && law.viscous != VISCOUS_SPLIT) {
        c_lub = lubrication_coefficient(c.rg, law.viscosity, kin.delta, law.delta0);
    }
    var c_lub_eff: real = 0.0;
    var out = PairForce(0.0, vec3<real>(0.0), vec3<real>(0.0), vec3<real>(0.0), false);
    if (kin.delta < 0.0) {
        let sq = overlap_root(law, kin.delta);
        var gn = normal_damping_applied(law, c, sq);
        if (c_lub > 0.0 && law.viscous == VISCOUS_EXPONENTIAL) {
            let gamma_n = normal_damping_physical(law, c, sq);
            let sum = gamma_n + c_lub;
            let ce = effective_damping(sum, c.meff, law.dt, VISCOUS_EXPONENTIAL);
            c_lub_eff = ce * c_lub / sum;
            gn = ce * gamma_n / sum;
        } else {
            c_lub_eff = c_lub;
        }
        let k = contact(law, c, kin.n, kin.delta, kin.ut, kin.vn, gn, sq, h, wr);
        out.ft = k.ft;
        out.xi = k.xi;
        out.roll = k.roll;
        out.contact = true;
        out.f_normal += k.fnc;
    } else if (c_lub > 0.0) {
        c_lub_eff = effective_damping(c_lub, c.meff, law.dt, law.viscous);
    }
    if (bonded) {
        out.f_normal += bridge_force(law, c.rcap, kin.delta, bridge);
        out.f_normal += c_lub_eff * kin.vn;
    }
    return out;
}
