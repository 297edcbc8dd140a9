// ---- forces: pairs (gathered), walls, gravity ----

// The laws' parameters from the uniform block (src/model/laws.rs LawParams), in `real`.
fn law_params() -> LawParams {
    let u = P.law;
    return LawParams(real(u.kn), real(u.kt), real(u.gamma_n), real(u.gamma_t), real(u.friction), real(u.kappa),
                     real(u.viscosity), real(u.delta0), real(P.step.x), VISCOUS, CLAMP_NORMAL, real(u.theta),
                     real(u.lambda_c), real(u.e_star), real(u.g_star), real(u.beta), NORMAL, DAMPING, TANGENTIAL,
                     CAPILLARY, ROLLING, real(u.rolling_friction));
}

struct ForceTorque {
    f: vec3<real>,
    // for pairs: sum of n x Ft (the torque is the radius times it); for walls the torque
    t: vec3<real>,
}

// Particle i's row of the list added to `acc`: the combined pair law (`pair_force`) for
// each listed pair within reach, the springs, contact flags and bond volumes written back;
// summed in the row's order (sorted by j), so the sum is the same at every launch. The
// normal and the gap come from the positions in their precision, the rest in `real`.
// Under the split treatment it also counts the row's damped pairs (`damped`); under a
// rolling law it sums the rolling torques on i (`rolled`: -M each, not scaled by the
// radius as the tangential forces' n x Ft are).
fn pair_forces(i: u32, law: LawParams, acc: ForceTorque) -> ForceTorque {
    let pi = pos[i];
    let vi = vel[i];
    let wi = omg[i];
    let mass = props[i].x;
    var out = acc;
    let base = row_base(i);
    for (var k = 0u; k < nbr_count[i]; k++) {
        var fl = nbr[base + k];
        let j = fl & JMASK;
        let pj = pos[j];
        let bonded = WET && (fl & BOND) != 0u;
        let dd = pj.xyz - pi.xyz;
        let rsum = pi.w + pj.w;
        if (dot(dd, dd) >= rsum * rsum && !bonded) {
            // Apart and unbonded: the spring is deleted (docs/model.md 3).
            if ((fl & CONTACT) != 0u) {
                nbr[base + k] = fl & ~CONTACT;
                hist[base + k] = vec4<real>(0.0, 0.0, 0.0, hist[base + k].w);
                if (ROLLING != ROLLING_NONE) {
                    roll[base + k] = vec4<real>(0.0);
                }
            }
            continue;
        }
        let dist = length(dd);
        let ri = real(pi.w);
        let rj = real(pj.w);
        let kin = contact_kinematics(vec3<real>(dd / dist), real(dist - pi.w - pj.w), vi.xyz, vel[j].xyz, wi.xyz,
                                     omg[j].xyz, ri, rj);
        let c = pair_constants(law, mass, props[j].x, ri, rj);
        var h = hist[base + k];
        var bridge = Bridge(0.0, 1.0);
        if (bonded) {
            let vb = bond_volume(props[i].y, nbonds[i], props[j].y, nbonds[j]);
            h.w = vb;
            bridge = bridge_of(law, min(ri, rj), max(ri, rj), vb);
        }
        var old_roll = vec3<real>(0.0);
        if (ROLLING != ROLLING_NONE) {
            old_roll = roll[base + k].xyz;
        }
        let pf = pair_force(law, kin, c, bonded, bridge, History(h.xyz, old_roll), wi.xyz - omg[j].xyz);
        fl = select(fl & ~CONTACT, fl | CONTACT, pf.contact);
        hist[base + k] = vec4<real>(pf.xi, h.w);
        if (ROLLING != ROLLING_NONE) {
            roll[base + k] = vec4<real>(pf.roll, 0.0);
            rolled -= pf.roll;
        }
        nbr[base + k] = fl;
        damped += u32(damps(fl));
        out.f += -pf.f_normal * kin.n + pf.ft;
        out.t += cross(kin.n, pf.ft);
    }
    return out;
}

// One wall contact (docs/model.md 8: the contact law with the wall's velocity at the
// contact point and m_eff = m_i), its spring from the previous step's entry of this wall;
// the particle's state read here, in `real`, so that particles away from the walls read
// none of it.
fn wall_contact(i: u32, law: LawParams, wall: u32, n: vec3<real>, delta: real, out_slot: u32) -> ForceTorque {
    let p = pos[i];
    let x = vec3<real>(p.xyz);
    let v = vel[i].xyz;
    let w = omg[i].xyz;
    let lever = real(p.w) * n;
    let cp = x + lever;
    let omega = real(P.drum2.x);
    let vw = vec3<real>(omega * cp.z, 0.0, -omega * cp.x);
    let u = (v + cross(w, lever)) - vw;
    let vn = dot(u, n);
    let ut = u - vn * n;
    let pr = props[i];
    var old = History(vec3<real>(0.0), vec3<real>(0.0));
    for (var q = 0u; q < WALL_SLOTS; q++) {
        let h = wall_hist[i * WALL_SLOTS + q];
        if (h.w == real(wall)) {
            old.xi = h.xyz;
            if (ROLLING != ROLLING_NONE) {
                old.roll = wall_roll[i * WALL_SLOTS + q].xyz;
            }
        }
    }
    let c = wall_constants(law, pr.x, real(p.w), pr.z, pr.w);
    let sq = overlap_root(law, delta);
    let k = contact(law, c, n, delta, ut, vn, normal_damping_applied(law, c, sq), sq, old,
                    w - vec3<real>(0.0, omega, 0.0));
    wall_hist_next[out_slot] = vec4<real>(k.xi, real(wall));
    wall_roll_next[out_slot] = k.roll;
    return ForceTorque(-k.fnc * n + k.ft, cross(lever, k.ft) - k.roll);
}

var<private> wall_hist_next: array<vec4<real>, 4>;
var<private> wall_roll_next: array<vec3<real>, 4>;
// The rolling torques on the particle from its pairs (-M each), under a rolling law.
var<private> rolled: vec3<real>;
// The split treatment's count of particle i's damped pairs and walls, kept by `forces` in
// frc[i].w for `damp` (src/model/laws.rs split_mass).
var<private> damped: u32;

// The walls particle i touches at this step of the submission added to `acc`, in the
// order of `Drum::contacts` (the three facets nearest its angle, the +y and -y end
// planes; a mesh's walls as `mesh_contacts` keeps them), their springs kept in its WALL_SLOTS history entries. The gaps in the
// positions' precision, the contact law in `real`.
fn wall_forces(i: u32, law: LawParams, acc: ForceTorque) -> ForceTorque {
    let p = pos[i];
    let x = p.xyz;
    let radius = p.w;
    let d = DrumShape(P.drum.x, P.drum.y, P.drum.z, P.drum.w);
    let s_now = clock[0];
    var out = acc;
    var nw = 0u;
    if (MESH) {
        let rot = turn[P.ens.z + s_now];
        mesh_contacts(to_drum(x, rot), radius);
        for (var q = 0u; q < mesh_count; q++) {
            let wf = wall_contact(i, law, mesh_wall[q], vec3<real>(to_lab(mesh_n[q], rot)), real(mesh_delta[q]), nw);
            out.f += wf.f;
            out.t += wf.t;
            nw += 1u;
        }
    } else if (near_mantle(d, x, radius)) {
        let k0 = nearest_facet(d, x, P.drum2.y + preal(s_now) * P.drum2.z);
        let turn_at = P.ens.z;
        for (var dk = -1; dk <= 1; dk++) {
            let k = facet_index(d, k0, dk);
            let g = facet_gap(d, x, radius, k, turn[turn_at + s_now], turn_at + TURN_FACETS);
            if (g.delta < 0.0 && nw < WALL_SLOTS) {
                let wf = wall_contact(i, law, k, vec3<real>(g.n), real(g.delta), nw);
                out.f += wf.f;
                out.t += wf.t;
                nw += 1u;
            }
        }
    }
    let nf = u32(facet_count(d));
    let dp = d.half_len - x.y - radius;
    if (!MESH && dp < 0.0 && nw < WALL_SLOTS) {
        let wf = wall_contact(i, law, nf, vec3<real>(0.0, 1.0, 0.0), real(dp), nw);
        out.f += wf.f;
        out.t += wf.t;
        nw += 1u;
    }
    let dm = d.half_len + x.y - radius;
    if (!MESH && dm < 0.0 && nw < WALL_SLOTS) {
        let wf = wall_contact(i, law, nf + 1u, vec3<real>(0.0, -1.0, 0.0), real(dm), nw);
        out.f += wf.f;
        out.t += wf.t;
        nw += 1u;
    }
    if (damps_contacts(law)) {
        damped += nw;
    }
    // Entries fill from the first, so the old ones end at the first NO_WALL: a
    // particle away from the walls reads one entry and writes none.
    for (var q = 0u; q < WALL_SLOTS; q++) {
        if (q < nw) {
            wall_hist[i * WALL_SLOTS + q] = wall_hist_next[q];
            if (ROLLING != ROLLING_NONE) {
                wall_roll[i * WALL_SLOTS + q] = vec4<real>(wall_roll_next[q], 0.0);
            }
        } else if (wall_hist[i * WALL_SLOTS + q].w != NO_WALL) {
            wall_hist[i * WALL_SLOTS + q] = vec4<real>(0.0, 0.0, 0.0, NO_WALL);
        } else {
            break;
        }
    }
    return out;
}

// The CPU's `forces` and `gather` in one kernel: gravity, the pair sum, the walls.
@compute @workgroup_size(WG)
fn forces(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (!enter_stepping(i)) {
        return;
    }
    let law = law_params();
    damped = 0u;
    rolled = vec3<real>(0.0);
    // Gravity, then the pairs in row order, then the walls: one fixed order of the sum.
    let pairs = pair_forces(i, law, ForceTorque(props[i].x * vec3<real>(P.gravity.xyz), vec3<real>(0.0)));
    var ft = ForceTorque(pairs.f, real(pos[i].w) * pairs.t);
    if (ROLLING != ROLLING_NONE) {
        ft.t += rolled;
    }
    if (DRUM) {
        ft = wall_forces(i, law, ft);
    }
    frc[i] = vec4<real>(ft.f, real(damped));
    trq[i] = vec4<real>(ft.t, 0.0);
}
