//! A drum from a mesh on the GPU (shaders/mesh.wgsl) held to the CPU reference
//! (src/model/mesh.rs): the same state of a wet bed tumbling in a drum with four lifter
//! bars, stepped on both.
mod common;

use common::*;
use glam::DVec3;
use std::sync::Arc;
use wetdem::engine::cpu::{CpuEngine, Particles};
use wetdem::engine::gpu::engine::{GpuEngine, GpuOptions, Precision};
use wetdem::model::drum::Drum;
use wetdem::model::laws::Viscous;
use wetdem::model::mesh::Mesh;

/// configs/meshes/lifters-4mm.stl at 0.4 scale: a 16 mm drum, 9.6 mm long, four bars
/// 1.6 mm high; 400 spheres of 1-1.5 mm (a third wet) poured into it, turning at 15 rad/s,
/// settled `settle` steps on the CPU.
fn lifter_bed(settle: u64, viscous: Viscous) -> CpuEngine {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/meshes/lifters-4mm.stl");
    let mesh = Mesh::from_stl(std::path::Path::new(path), 0.4, 1.1 * 7.5e-4).unwrap();
    let (d, l) = (2.0 * mesh.radius, mesh.y_range.1 - mesh.y_range.0);
    let drum = Drum::from_mesh(Arc::new(mesh), d, l, 15.0);
    let (pos, rad) = wetdem::experiment::bed::pour(&drum, &[1e-3, 1.25e-3, 1.5e-3], &[200, 120, 80], 3).unwrap();
    let mut p = Particles::default();
    for (k, (x, r)) in pos.into_iter().zip(rad).enumerate() {
        p.push(x, DVec3::ZERO, DVec3::ZERO, r, k % 3 == 0);
    }
    let mut prm = params(1.5e-5);
    prm.gravity = DVec3::new(0.0, 0.0, -9.81);
    prm.viscous = viscous;
    (prm.gamma_n, prm.gamma_t) = (4e-2, 4e-2);
    let mut e = engine(p, prm, Some(drum));
    e.run(settle).unwrap();
    e
}

fn worst(a: &CpuEngine, b: &CpuEngine) -> f64 {
    (0..a.len()).map(|i| (a.p.pos[i] - b.p.pos[i]).length()).fold(0.0, f64::max)
}

/// Wall contacts of the bed (particles' history entries).
fn wall_contacts(e: &CpuEngine) -> usize {
    (0..e.len()).map(|i| e.wall_springs(i).len()).sum()
}

/// The f64 kernels against the CPU over 200 steps from the same state: both find the same
/// triangles with the same arithmetic in f64 and differ in summation order only, so the
/// built-in drum's f64 bound (tests/gpu_engine.rs: 1e-11 d_min, chaos over 200 steps
/// amplifying rounding of 1e-15 d_min) holds; a missed triangle, a wrong patch or normal
/// moves a wall's sphere by far more (a sphere leaving a 1e-7 overlap unpushed moves 1e-5
/// d_min in 200 steps). And f32 within the built-in drum's f32 bound, 5e-3 d_min (its
/// rounding of 5e-7 d_min a step amplified over 200 steps). Bonds identical.
#[test]
fn the_gpu_follows_the_cpu_in_a_drum_with_lifters() {
    let d_min = 1e-3;
    let start = lifter_bed(3000, Viscous::Exponential);
    let walls = wall_contacts(&start);
    assert!(walls > 40, "the bed must lie on the mesh ({walls} wall contacts)");
    let mut cpu = lifter_bed(3000, Viscous::Exponential);
    cpu.run(200).unwrap();
    for (precision, ctx, bound) in [(Precision::F64, gpu_context_f64(), 1e-11), (Precision::F32, gpu_context(), 5e-3)] {
        let opt = GpuOptions { precision, ..Default::default() };
        let mut gpu = GpuEngine::with_options(ctx, &start, &opt).unwrap();
        let mut g = lifter_bed(3000, Viscous::Exponential);
        gpu.run(200).unwrap();
        gpu.download(&mut g);
        let w = worst(&cpu, &g) / d_min;
        println!("{precision:?} GPU vs CPU in the lifter drum: {w:.2e} d_min after 200 steps, {walls} wall contacts at the start, moved {:.2e} d_min", worst(&cpu, &start) / d_min);
        assert!(w < bound, "{precision:?}: after 200 steps positions differ by {w:e} d_min");
        assert_eq!(gpu.bonds(), cpu.bonds(), "{precision:?}: bonds differ");
    }
    assert!(worst(&cpu, &start) / d_min > 1e-2, "the bed must move");
}

/// The split treatment's damping update finds each wall again from its patch
/// (`mesh_patch_gap`): f64 against the CPU (which keeps the force pass's gaps) within the
/// same 1e-11 d_min.
#[test]
fn the_split_damping_on_the_gpu_follows_the_cpu_in_a_drum_with_lifters() {
    let d_min = 1e-3;
    let start = lifter_bed(3000, Viscous::Split);
    assert!(start.split());
    let opt = GpuOptions { precision: Precision::F64, ..Default::default() };
    let mut gpu = GpuEngine::with_options(gpu_context_f64(), &start, &opt).unwrap();
    let mut g = lifter_bed(3000, Viscous::Split);
    gpu.run(200).unwrap();
    gpu.download(&mut g);
    let mut cpu = lifter_bed(3000, Viscous::Split);
    cpu.run(200).unwrap();
    let w = worst(&cpu, &g) / d_min;
    println!("split f64 GPU vs CPU in the lifter drum: {w:.2e} d_min after 200 steps");
    assert!(w < 1e-11, "after 200 steps positions differ by {w:e} d_min");
    assert_eq!(gpu.bonds(), cpu.bonds());
}
