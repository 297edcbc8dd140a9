// The GPU engine's step: the interface of its kernels (override constants, the uniform
// block, the bindings, the control block), then one file per phase in this folder
// (integrate, lists, binning, reorder, bonds, forces, damping), appended to laws.wgsl and drum.wgsl
// when the module is built (src/engine/gpu/layout.rs: static text, no templating). Forces,
// velocities and springs in `real`, positions, the uniform block and the drum's turn in
// `preal` (f32 and f32, mixed f32 and f64, or f64 and f64 where the adapter has
// SHADER_F64: the preludes position_*.wgsl and real_*.wgsl, chosen at start-up),
// positions relative to the drum centre.
// Specialised at pipeline creation by override constants (WET, DRUM, VISCOUS...) rather than
// by run-time branches. The phases have the CPU engine's names (docs/gpu.md): kick_drift,
// the list build, bond_update, forces (the CPU's forces and gather in one kernel), kick.
//
// Per step: kick_drift -> decide -> [count_cells -> scan_cells -> scatter ->
// [sort_cells -> permute -> permute_commit] -> build -> commit] (indirect: zero
// workgroups unless some member's particle moved half the skin or a member re-sorts at
// this step, where the host records `decide` with RESORT and the re-sort's kernels) -> bond_update (WET:
// bonds and their counts) -> forces (gather per particle, walls, gravity) -> [damp, per
// sweep (the split treatment's damping update)]; the second half kick is fused into the
// next step's kick_drift (and a submission ends with `kick`). No float atomics: forces are gathered per particle from full neighbour lists
// sorted by index, so the sums have a fixed order.
//
// An ensemble: the engine holds one or more independent scenes (members), their particles
// one after another in every array, each member with its own parameters (`PM[m]`), cell
// grid (its cells one after another too), turn table rows, list decisions and re-sorts.
// Every per-particle kernel starts by loading its particle's member's parameters into
// `P` (`enter`); no pair, cell or list crosses members, so a member steps exactly as it
// would alone.

override WET: bool = true;
override DRUM: bool = true;
// the drum's walls from a mesh (shaders/mesh.wgsl) instead of its facets
override MESH: bool = false;
// invocations a workgroup of the per-particle kernels (the host dispatches n / WG groups)
override WG: u32 = 64u;
override CLAMP_NORMAL: bool = false;
// the viscous treatment (laws.wgsl VISCOUS_*)
override VISCOUS: u32 = 0u;
// the split treatment's damping sweeps a step, and which half of `damp_dv` a `damp`
// sweep starts from (0: none, its first sweep; 1: the first half; 2: the second)
override SWEEPS: u32 = 1u;
override DAMP_FROM: u32 = 0u;
// `decide`'s variant for the steps that re-sort (the host's schedule, every
// numerics.reorder_steps steps): it rebuilds whatever moved and re-sorts first.
override RESORT: bool = false;

// The sub-models the laws run (laws/*.wgsl `NORMAL_*`, `DAMPING_*`, `TANGENTIAL_*`,
// `CAPILLARY_*`; src/model/laws/ the enums, held equal by tests/gpu_layout.rs).
override NORMAL: u32 = 0u;
override DAMPING: u32 = 0u;
override TANGENTIAL: u32 = 0u;
override CAPILLARY: u32 = 0u;
override ROLLING: u32 = 0u;

// A member's laws' parameters (src/engine/gpu/layout.rs `LawUniform`, member by member:
// tests/gpu_layout.rs parses this file with naga and holds the names, offsets and size
// to the Rust struct's), in the positions' precision; the laws take them through
// law_params, in `real`.
struct LawUniform {
    kn: preal,
    kt: preal,
    gamma_n: preal,
    gamma_t: preal,
    friction: preal,
    // 2 pi gamma_s cos(theta)
    kappa: preal,
    // contact angle (rad)
    theta: preal,
    viscosity: preal,
    delta0: preal,
    lambda_c: preal,
    e_star: preal,
    g_star: preal,
    beta: preal,
    rolling_friction: preal,
    unused0: preal,
    unused1: preal,
}

// One member's parameters, in the positions' precision: the drum's geometry and dt meet
// positions there.
struct Uniforms {
    gravity: vec4<preal>,     // xyz
    law: LawUniform,
    // dt, half skin^2, unused, unused
    step: vec4<preal>,
    // drum: apothem, half chord, half length, facet angle
    drum: vec4<preal>,
    // drum: omega, phase at the submission's first step, omega*dt, circle radius^2
    drum2: vec4<preal>,
    // grid origin xyz, cell size
    grid: vec4<preal>,
    // unused, skin, unused, unused
    reach: vec4<preal>,
    // grid dims xyz, the member's particles (the same offsets in f32 and f64)
    dims: vec4<u32>,
    // the member's first particle, its first cell, its rows of `turn`, its index
    ens: vec4<u32>,
}

// The whole engine: particles and cells of all members, members.
struct Ensemble {
    n: u32,
    cells: u32,
    members: u32,
    // where a drum's mesh starts in `turn` (shaders/mesh.wgsl)
    mesh_at: u32,
}

const MEMBERS_MAX: u32 = 64u;

@group(0) @binding(0) var<uniform> PM: array<Uniforms, MEMBERS_MAX>;
// The current particle's member's parameters (set by `enter`).
var<private> P: Uniforms;
@group(0) @binding(1) var<storage, read_write> pos: array<vec4<preal>>;   // xyz, radius
@group(0) @binding(2) var<storage, read_write> vel: array<vec4<real>>;    // xyz, 1/m
@group(0) @binding(3) var<storage, read_write> omg: array<vec4<real>>;    // xyz, 1/I
@group(0) @binding(4) var<storage, read_write> frc: array<vec4<real>>;
@group(0) @binding(5) var<storage, read_write> trq: array<vec4<real>>;
@group(0) @binding(6) var<storage, read_write> refp: array<vec4<preal>>;
@group(0) @binding(7) var<storage, read_write> props: array<vec4<real>>; // mass, liquid, wall gn, wall gt
// The control block, 16 u32s and MEMBER_WORDS a member (1 KB), its slots by name (mirrored by
// src/engine/gpu/layout.rs `ctrl`; the host reads it back after each submission).
const CTRL_UNSTABLE: u32 = 1u;    // the first unstable particle: index << 2 | code, or ~0
const CTRL_OVERFLOW: u32 = 2u;    // particles whose rows ran out of slots
const CTRL_NEED: u32 = 3u;        // the most a full row wanted, thousandths of its width
const CTRL_BONDS: u32 = 4u;       // bonds compacted for the host
const CTRL_RESORTS: u32 = 6u;     // steps with a re-sort (of some member) so far
const CTRL_BUILDS: u32 = 13u;     // steps with a list build (of some member) so far
// Then MEMBER_WORDS words a member from CTRL_MEMBERS (read back with the block):
const CTRL_MEMBERS: u32 = 16u;
const MEMBER_WORDS: u32 = 4u;
const M_MOVED: u32 = 0u;          // some particle moved past half the skin since the build
const M_BUILD: u32 = 1u;          // this step: 0 no build, 1 a build, 2 a re-sort and a build
const M_BUILDS: u32 = 2u;         // list builds so far
const M_RESORTS: u32 = 3u;        // re-sorts so far

@group(0) @binding(8) var<storage, read_write> ctrl: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read_write> cell_count: array<atomic<u32>>;
@group(0) @binding(10) var<storage, read_write> cell_start: array<u32>;
@group(0) @binding(11) var<storage, read_write> cell_items: array<u32>;
// The lists: each particle's row is its own range of slots, sized by its radius
// (`row_start`); a slot holds j (bits 0-29) and the pair's CONTACT and BOND flags (bits
// 30, 31). A rebuild writes the new_ arrays from the current ones and `commit` copies them
// back: two arrays of one list, not one of two, so that no binding is larger than one
// list's springs (16 bytes a slot in f32).
@group(0) @binding(12) var<storage, read_write> nbr_count: array<u32>;
@group(0) @binding(13) var<storage, read_write> nbr: array<u32>;
@group(0) @binding(14) var<storage, read_write> hist: array<vec4<real>>;  // spring xyz, bond liquid
@group(0) @binding(15) var<storage, read_write> new_count: array<u32>;
@group(0) @binding(16) var<storage, read_write> new_nbr: array<u32>;
@group(0) @binding(17) var<storage, read_write> new_hist: array<vec4<real>>;
@group(0) @binding(20) var<storage, read_write> nbonds: array<u32>;
@group(0) @binding(21) var<storage, read_write> wall_hist: array<vec4<real>>; // 4 per particle: xi, wall index
// The drum's turn, from the host in f64: (cos, sin) of its phase at step s of the
// submission at index s, and of facet k's angle in the drum at TURN_FACETS + k; a facet's
// normal is their product, so the kernels need no sine or cosine. After every member's
// rows, from E.mesh_at, a drum mesh's triangles (shaders/mesh.wgsl; they share this
// binding, as the bins share member_of's, within the adapters' 32 storage buffers).
@group(0) @binding(18) var<storage, read> turn: array<vec2<preal>>;
// The re-sort (`permute`, `permute_commit`): the moved particles' vec4s, PERMUTED a
// particle (in `preal`, which holds every real exactly), before they are copied back;
// `moved_u` the inverse permutation (old index ->
// new, first n) and the moved `orig` (next n); `orig` the index each particle had when
// the engine was made (the host maps its outputs through it).
@group(0) @binding(19) var<storage, read_write> moved: array<vec4<preal>>;
@group(0) @binding(22) var<storage, read_write> moved_u: array<u32>;
@group(0) @binding(23) var<storage, read_write> orig: array<u32>;
// 10 vec4s; 14 under a rolling law (the 4 wall contacts' torques follow the springs)
override PERMUTED: u32 = 10u;
// Steps of the submission done (written by `decide` alone, zeroed by the host at each
// submission): a plain load for every invocation, where an atomic one cost more.
// From CLOCK_DUE, written by the host: for each step s of the submission two u32s whose
// bit m says member m re-sorts at that step (`decide`'s RESORT variant reads them).
@group(0) @binding(24) var<storage, read_write> clock: array<u32>;
const CLOCK_DUE: u32 = 4u;
@group(0) @binding(25) var<uniform> E: Ensemble;
// Each particle's member (the re-sort moves particles within their member only); after
// the n particles', a drum mesh's bins (shaders/mesh.wgsl).
@group(0) @binding(26) var<storage, read> member_of: array<u32>;
// Each particle's row, by its index at creation (`orig`): slots row_start[c] ..
// row_start[c + 1] of the lists, sized by the host from its radius (a larger sphere has
// room for more small neighbours); the rows stay where they are when the particles are
// re-sorted, so that a row is found through `orig` (src/engine/gpu/build.rs row_widths).
@group(0) @binding(28) var<storage, read> row_start: array<u32>;
// Under a rolling law (ROLLING): each slot's rolling torque (xyz) beside its spring in
// `hist`, the rebuild's copy, and each particle's WALL_SLOTS wall contacts' (in the order
// of wall_hist's entries); a word each otherwise.
@group(0) @binding(29) var<storage, read_write> roll: array<vec4<real>>;
@group(0) @binding(30) var<storage, read_write> new_roll: array<vec4<real>>;
@group(0) @binding(31) var<storage, read_write> wall_roll: array<vec4<real>>;
// The split treatment's damping update of this step (`damp`): four a particle, two
// halves of Δv, Δω summed over the sweeps so far, each sweep reading one half and
// writing the other; the next `kick_drift` (or `kick`) adds the last sweep's half.
@group(0) @binding(27) var<storage, read_write> damp_dv: array<vec4<real>>;

// The rebuild's indirect dispatch arguments (x, 1, 1 workgroups each), at these u32
// indices (mirrored by src/engine/gpu/layout.rs `args`): a group per WG particles, the
// cell scan's groups, one group, and the same for a re-sorting build only.
const ARGS_PARTICLES: u32 = 0u;
const ARGS_CELLS: u32 = 3u;
const ARGS_ONE: u32 = 6u;
const ARGS_SORT_PARTICLES: u32 = 9u;
const ARGS_SORT_CELLS: u32 = 12u;
// The rebuild's indirect dispatch sizes (particles, cells, one group), written by
// `decide` only: it is bound in group 1, which only decide's pipeline layout has, so
// the buffer is never storage and indirect in the same dispatch.
@group(1) @binding(0) var<storage, read_write> args: array<u32>;
// Bonds compacted for the host at granule samples: (i, j) engine indices, i < j, in
// whatever order the invocations reach them (the host sorts); ctrl[CTRL_BONDS] counts them.
@group(1) @binding(1) var<storage, read_write> bond_out: array<u32>;

const CONTACT: u32 = 0x40000000u;
const BOND: u32 = 0x80000000u;
const JMASK: u32 = 0x3fffffffu;
// A wall spring's w: the wall's index (facets, then the two end planes), or NO_WALL.
const NO_WALL: real = -1.0;

fn n_particles() -> u32 {
    return E.n;
}

// Particle i's member's parameters into P: the first thing of every per-particle kernel.
fn enter(i: u32) {
    P = PM[member_of[i]];
}

// Whether the current particle's member still steps (the host retires a member whose
// run is over by giving it no particles: its own are left as they are).
fn stepping() -> bool {
    return P.dims.w != 0u;
}

// A per-particle kernel's entry: whether thread i holds a particle whose member still
// steps (its member's parameters then in P).
fn enter_stepping(i: u32) -> bool {
    if (i >= n_particles()) {
        return false;
    }
    enter(i);
    return stepping();
}

// Member m's control word `what` (M_*).
fn member_slot(m: u32, what: u32) -> u32 {
    return CTRL_MEMBERS + MEMBER_WORDS * m + what;
}

// This step's build of the current particle's member (M_BUILD: 0, 1 or 2).
fn build_mode() -> u32 {
    return atomicLoad(&ctrl[member_slot(P.ens.w, M_BUILD)]);
}

// First slot of particle i's row ...
fn row_base(i: u32) -> u32 {
    return row_start[orig[i]];
}

// ... and the slots it has.
fn row_width(i: u32) -> u32 {
    let c = orig[i];
    return row_start[c + 1u] - row_start[c];
}
