// Evaluates every law of laws.wgsl on a table of inputs, for tests/gpu_laws.rs.
// (Appended to laws.wgsl when the module is built.)

struct Case {
    ri: vec4<real>, rj: vec4<real>, vi: vec4<real>, vj: vec4<real>, wi: vec4<real>, wj: vec4<real>,
    xi: vec4<real>,
    // radius_i, radius_j, mass_i, mass_j
    a: vec4<real>,
    // kn, kt, gamma_n, gamma_t
    b: vec4<real>,
    // mu, dt, kappa, theta
    c: vec4<real>,
    // vb, lambda_c, viscosity, delta0
    d: vec4<real>,
}

struct Result {
    n: vec4<real>,      // n, delta
    ut: vec4<real>,     // ut, vn
    ft: vec4<real>,     // tangential force, normal contact force
    xi: vec4<real>,     // new spring, capillary force
    e: vec4<real>,      // effective damping (explicit, exponential), rupture distance, lambda
    f: vec4<real>,      // lubrication coefficient, bond volume (1 and 2 bonds), effective mass
}

@group(0) @binding(0) var<storage, read> cases: array<Case>;
@group(0) @binding(1) var<storage, read_write> results: array<Result>;

@compute @workgroup_size(64)
fn probe(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k >= arrayLength(&cases)) {
        return;
    }
    let c = cases[k];
    let kin = pair_kinematics(c.ri.xyz, c.rj.xyz, c.vi.xyz, c.vj.xyz, c.wi.xyz, c.wj.xyz, c.a.x, c.a.y);
    let meff = effective_mass(c.a.z, c.a.w);
    let gn = effective_damping(c.b.z, meff, c.c.y, true);
    let fnc = normal_contact_force(c.b.x, gn, kin.delta, kin.vn, false);
    let gt = effective_damping(c.b.w, 2.0 / 7.0 * meff, c.c.y, true);
    let t = tangential_force(c.xi.xyz, kin.ut, kin.n, c.c.y, c.b.y, gt, c.c.x, fnc);
    let vb = c.d.x;
    let d_rupt = rupture_distance(c.c.w, vb);
    let rmin = min(c.a.x, c.a.y);
    let rmax = max(c.a.x, c.a.y);
    let rg = sqrt(rmin * rmax);
    let rh = 2.0 * rmin * rmax / (rmin + rmax);
    let lambda = capillary_lambda(c.d.y, rmax / rmin, vb, rh);
    let fc = capillary_force(c.c.z, rg, kin.delta, lambda, d_rupt);
    let lub = lubrication_coefficient(rg, c.d.z, kin.delta, c.d.w);
    results[k] = Result(
        vec4<real>(kin.n, kin.delta),
        vec4<real>(kin.ut, kin.vn),
        vec4<real>(t.ft, fnc),
        vec4<real>(t.xi, fc),
        vec4<real>(effective_damping(c.b.z, meff, c.c.y, false), gn, d_rupt, lambda),
        vec4<real>(lub, bond_volume(vb * 0.5, 1u, vb * 0.5, 1u), bond_volume(vb, 2u, vb, 2u), meff),
    );
}
