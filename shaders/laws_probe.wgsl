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
    // the combined law's switches: bonded (1 or 0), the treatment (VISCOUS_*), clamp_normal
    // (1 or 0), the split update's counts n_i + 8 n_j
    flags: vec4<real>,
}

struct Result {
    n: vec4<real>,      // n, delta
    ut: vec4<real>,     // ut, vn
    ft: vec4<real>,     // tangential force, normal contact force
    xi: vec4<real>,     // new spring, capillary force
    e: vec4<real>,      // effective damping (explicit, exponential), rupture distance, lambda
    f: vec4<real>,      // lubrication coefficient, bond volume (1 and 2 bonds), effective mass
    g: vec4<real>,      // pair_force: tangential force, normal force
    h: vec4<real>,      // pair_force: new spring, contact (1 or 0)
    i: vec4<real>,      // pair_damping: tangential impulse, normal impulse
    j: vec4<real>,      // split_mass, unused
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
    let gn = effective_damping(c.b.z, meff, c.c.y, VISCOUS_EXPONENTIAL);
    let fnc = normal_contact_force(c.b.x, gn, kin.delta, kin.vn, false);
    let gt = effective_damping(c.b.w, 2.0 / 7.0 * meff, c.c.y, VISCOUS_EXPONENTIAL);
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
    let pf = pair_force_case(c, kin, meff, rg, Bridge(d_rupt, lambda));
    // The split update on the case: its counts, its spring's force as the spring, half
    // the case's dt.
    let counts = u32(c.flags.w);
    let msplit = split_mass(counts % 8u, 1.0 / c.a.z, counts / 8u, 1.0 / c.a.w);
    let law = case_law(c);
    let pc = pair_constants(law, c.a.z, c.a.w, c.a.x, c.a.y);
    let dm = pair_damping(law, pc, 0.5 * c.c.y, kin, msplit, c.flags.x != 0.0, -c.b.y * c.xi.xyz);
    results[k] = Result(
        vec4<real>(kin.n, kin.delta),
        vec4<real>(kin.ut, kin.vn),
        vec4<real>(t.ft, fnc),
        vec4<real>(t.xi, fc),
        vec4<real>(effective_damping(c.b.z, meff, c.c.y, VISCOUS_EXPLICIT), gn, d_rupt, lambda),
        vec4<real>(lub, bond_volume(vb * 0.5, 1u, vb * 0.5, 1u), bond_volume(vb, 2u, vb, 2u), meff),
        vec4<real>(pf.ft, pf.f_normal),
        vec4<real>(pf.xi, select(real(0.0), real(1.0), pf.contact)),
        vec4<real>(dm.jt, dm.jn),
        vec4<real>(msplit, 0.0, 0.0, 0.0),
    );
}

// The case's laws: its treatment (flags.y: VISCOUS_*), its clamp.
fn case_law(c: Case) -> LawParams {
    return LawParams(c.b.x, c.b.y, c.b.z, c.b.w, c.c.x, c.c.z, c.d.z, c.d.w, c.c.y, u32(c.flags.y), c.flags.z != 0.0,
                     c.c.w, c.d.y, 0.0, 0.0, 0.0, NORMAL_LINEAR, DAMPING_DASHPOT, TANGENTIAL_LINEAR, CAPILLARY_RICHEFEU,
                     ROLLING_NONE, 0.0);
}

// The combined pair law on a case, its dashpots under the case's own treatment.
fn pair_force_case(c: Case, kin: PairKinematics, meff: real, rg: real, bridge: Bridge) -> PairForce {
    let law = case_law(c);
    let pc = pair_constants(law, c.a.z, c.a.w, c.a.x, c.a.y);
    return pair_force(law, kin, pc, c.flags.x != 0.0, bridge, History(c.xi.xyz, vec3<real>(0.0)), vec3<real>(0.0));
}

// ---- the drum's facet search (drum.wgsl) against `Drum::contacts` ----

struct DrumCase {
    // centre, radius
    x: vec4<real>,
    // apothem, half chord, half length, facet angle
    shape: vec4<real>,
    // the drum's phase, its cos and sin, unused
    phase: vec4<real>,
}

struct DrumResult {
    // the walls' indices (-1: none)
    wall: vec4<real>,
    // per wall: normal, gap
    n: array<vec4<real>, 4>,
}

@group(0) @binding(2) var<storage, read> turn: array<vec2<preal>>;
@group(0) @binding(3) var<storage, read> drum_cases: array<DrumCase>;
@group(0) @binding(4) var<storage, read_write> drum_results: array<DrumResult>;

@compute @workgroup_size(64)
fn probe_drum(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x;
    if (k >= arrayLength(&drum_cases)) {
        return;
    }
    let c = drum_cases[k];
    let d = DrumShape(c.shape.x, c.shape.y, c.shape.z, c.shape.w);
    var r: DrumResult;
    r.wall = vec4<real>(-1.0);
    // The contact list as the kernel's wall_forces walks it.
    let x = c.x.xyz;
    let radius = c.x.w;
    var m = 0u;
    if (near_mantle(d, x, radius)) {
        let k0 = nearest_facet(d, x, c.phase.x);
        for (var dk = -1; dk <= 1; dk++) {
            let kk = facet_index(d, k0, dk);
            let g = facet_gap(d, x, radius, kk, c.phase.yz, TURN_FACETS);
            if (g.delta < 0.0 && m < WALL_SLOTS) {
                r.wall[m] = real(kk);
                r.n[m] = vec4<real>(g.n, g.delta);
                m += 1u;
            }
        }
    }
    let nf = u32(facet_count(d));
    let dp = d.half_len - x.y - radius;
    if (dp < 0.0 && m < WALL_SLOTS) {
        r.wall[m] = real(nf);
        r.n[m] = vec4<real>(0.0, 1.0, 0.0, dp);
        m += 1u;
    }
    let dm = d.half_len + x.y - radius;
    if (dm < 0.0 && m < WALL_SLOTS) {
        r.wall[m] = real(nf + 1u);
        r.n[m] = vec4<real>(0.0, -1.0, 0.0, dm);
        m += 1u;
    }
    drum_results[k] = r;
}
