// ---- integration ----

@compute @workgroup_size(WG)
fn kick_drift(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (!enter_stepping(i)) {
        return;
    }
    let dt = P.step.x;
    let half = real(0.5 * dt);
    var v = vel[i];
    var w = omg[i];
    // The previous step's second half kick, except at a submission's first step (the
    // previous submission ended with `kick`); two separate adds, as unfused.
    if (clock[0] > 0u) {
        v = vec4<real>(v.xyz + half * v.w * frc[i].xyz, v.w);
        w = vec4<real>(w.xyz + half * w.w * trq[i].xyz, w.w);
        if (VISCOUS == VISCOUS_SPLIT) {
            let at = damp_half_last(i);
            v = vec4<real>(v.xyz + damp_dv[at].xyz, v.w);
            w = vec4<real>(w.xyz + damp_dv[at + 1u].xyz, w.w);
        }
    }
    v = vec4<real>(v.xyz + half * v.w * frc[i].xyz, v.w);
    w = vec4<real>(w.xyz + half * w.w * trq[i].xyz, w.w);
    let p = pos[i];
    // The drift in the positions' precision (a 10 um sphere's 3e-12 m a step is a few
    // f32 ulps of its position).
    let dx = dt * vec3<preal>(v.xyz);
    let x = p.xyz + dx;
    vel[i] = v;
    omg[i] = w;
    pos[i] = vec4<preal>(x, p.w);
    var code = 0u;
    // NaN compares false with everything.
    if (!(abs(x.x) < 3.0e38 && abs(x.y) < 3.0e38 && abs(x.z) < 3.0e38 && abs(w.x) < 3.0e38)) {
        code = 1u;
    } else if (dot(dx, dx) > p.w * p.w) {
        code = 2u;
    } else if (DRUM && (x.x * x.x + x.z * x.z > P.drum2.w || abs(x.y) > P.drum.z)) {
        code = 3u;
    }
    if (code != 0u) {
        atomicMin(&ctrl[CTRL_UNSTABLE], (i << 2u) | code);
    }
    // Some particle moved past half the skin since the build: rebuild its member. Rare,
    // so a store only then (atomics on one address from every invocation were a tenth
    // of the step on lavapipe).
    let m = x - refp[i].xyz;
    if (dot(m, m) > P.step.y) {
        atomicStore(&ctrl[member_slot(P.ens.w, M_MOVED)], 1u);
    }
}


// The second half kick, after every particle's forces (which read the neighbours'
// half-step velocities) are done, and the split treatment's damping update.
@compute @workgroup_size(WG)
fn kick(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (!enter_stepping(i)) {
        return;
    }
    let half = real(0.5 * P.step.x);
    let v = vel[i];
    let w = omg[i];
    var vn = v.xyz + half * v.w * frc[i].xyz;
    var wn = w.xyz + half * w.w * trq[i].xyz;
    if (VISCOUS == VISCOUS_SPLIT) {
        let at = damp_half_last(i);
        vn += damp_dv[at].xyz;
        wn += damp_dv[at + 1u].xyz;
    }
    vel[i] = vec4<real>(vn, v.w);
    omg[i] = vec4<real>(wn, w.w);
}
