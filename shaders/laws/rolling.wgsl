// The rolling sub-model (src/model/laws/rolling.rs): none, or epsd, the elastic-plastic
// torque of LIGGGHTS's rolling_friction epsd2: M += k_r w_t dt (w_t the relative spin's
// part in the tangent plane), k_r = 2.25 k_n mu_r^2 R_eff^2, capped at
// mu_r R_eff max(F_n, 0); the torque on i is -M.
const ROLLING_NONE: u32 = 0u;
const ROLLING_EPSD: u32 = 1u;

// The new rolling torque M from the last one, with the normal stiffness kn and force fnc
// at this overlap, the rolling radius reff, the relative spin wr = w_i - w_j and normal n.
fn rolling_torque(law: LawParams, kn: real, fnc: real, reff: real, wr: vec3<real>, n: vec3<real>,
                  old: vec3<real>) -> vec3<real> {
    let mu_r = law.rolling_friction;
    let kr = 2.25 * kn * (mu_r * mu_r) * (reff * reff);
    let wt = wr - dot(wr, n) * n;
    let m = old + (kr * law.dt) * wt;
    let cap = mu_r * reff * max(fnc, 0.0);
    let m2 = dot(m, m);
    if (m2 > cap * cap) {
        return m * (cap / sqrt(m2));
    }
    return m;
}
