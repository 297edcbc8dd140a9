//! The shipped presets give the bits they gave before the contact-model seam (issue 35):
//! each preset's bed is poured, stepped dry, wetted and stepped wet on the CPU engine, and
//! a digest of every particle's position, velocity and spin bits is held to the one the
//! build before the seam (85c70af) printed for the same steps. Any change to the default
//! laws' operations or their order moves at least one bit of 3000-5000 particles over
//! hundreds of contact steps, so the digest differs; no tolerance is allowed.
//!
//! A change meant to move results re-records the digests (`cargo test --release --test
//! preset_bits -- --nocapture` prints them) and says so with the closed forms and the
//! bench's errors, as the standards ask.

mod common;

use wetdem::engine::cpu::CpuEngine;
use wetdem::experiment::run::{setup, wet_bed};
use wetdem::experiment::scene::load_scene_or_preset;

/// FNV-1a over the bits of every particle's state, in id order.
fn digest(e: &CpuEngine) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for i in e.index_of_id() {
        for v in [e.p.pos[i], e.p.vel[i], e.p.omega[i]] {
            for x in v.to_array() {
                for b in x.to_bits().to_le_bytes() {
                    h ^= b as u64;
                    h = h.wrapping_mul(0x100000001b3);
                }
            }
        }
    }
    h
}

/// `dry` steps of the poured bed, the wetting, then `wet` steps: the digest after each part.
fn run_preset(name: &str, dry: u64, wet: u64) -> (u64, u64) {
    let (scene, src) = load_scene_or_preset(std::path::Path::new(name), &[]).expect("preset");
    let mut st = setup(&scene, &src).expect("setup");
    st.engine.set_threads(2);
    st.engine.run(dry).expect("dry steps");
    let a = digest(&st.engine);
    if let Some(plan) = &st.bed {
        wet_bed(&mut st.engine, plan);
    }
    st.engine.run(wet).expect("wet steps");
    println!("{name}: {} contacts, {} bonds at the end", st.engine.contacts(), st.engine.bonds().len());
    (a, digest(&st.engine))
}

/// The digests 85c70af printed (before the seam), per preset: after the dry steps and after
/// the wet ones. At the end quick holds 3246 contacts and 327 bonds, paper-mm 3472 and 242
/// (the dry contacts in lanes, walls, bonds), paper-table1 74 and 73 (the split update at
/// 10 um), the wet cluster 3135 bonded contacts (the scalar law).
const BEFORE: [(&str, u64, u64, u64, u64); 4] = [
    ("quick", 4000, 3000, 0x5dcb898244062946, 0x3937f75f37ccd1c6),
    ("paper-mm", 3000, 2000, 0xdbbe9a39fcc6a489, 0x8ea309c25d984d49),
    ("paper-table1", 1500, 1500, 0xc121323e7211bd65, 0x2c70c1b17237e9b3),
    ("bench/cluster-5k", 1500, 0, 0xb64aef19b8cda8c0, 0xb64aef19b8cda8c0),
];

#[test]
fn presets_give_the_bits_they_gave_before_the_seam() {
    let mut wrong = Vec::new();
    for (name, dry, wet, a0, b0) in BEFORE {
        let (a, b) = run_preset(name, dry, wet);
        println!("(\"{name}\", {dry}, {wet}, {a:#018x}, {b:#018x}),");
        if (a, b) != (a0, b0) {
            wrong.push(name);
        }
    }
    assert!(wrong.is_empty(), "these presets' bits moved: {wrong:?}");
}

/// The GPU engine's twin on the software adapter (lavapipe, whose bits are the same run
/// after run): each preset's CPU state after its dry steps and wetting handed to the GPU
/// engine (f32, and f64 where the adapter has SHADER_F64), stepped, downloaded, digested.
/// Recorded on lavapipe (the adapter CI has); another adapter's kernels round differently
/// (its own compiler, fused operations), so there the digests are printed, not compared.
const GPU_BEFORE: [(&str, u64, u64, u64, u64); 2] = [
    ("quick", 2000, 1000, 0x00cc825e0998d60d, 0xbf470cf594b37f43),
    ("paper-table1", 500, 500, 0x58c877cdbe84d94f, 0x8b6d694534575edc),
];

#[test]
fn gpu_presets_give_the_bits_they_gave_before_the_seam() {
    use wetdem::engine::gpu::engine::{GpuEngine, GpuOptions, Precision};
    let mut wrong = Vec::new();
    let lavapipe = common::gpu_context().adapter.name.contains("llvmpipe");
    for (name, dry, steps, f32_0, f64_0) in GPU_BEFORE {
        let (scene, src) = load_scene_or_preset(std::path::Path::new(name), &[]).expect("preset");
        let mut st = setup(&scene, &src).expect("setup");
        st.engine.run(dry).expect("dry steps");
        if let Some(plan) = &st.bed {
            wet_bed(&mut st.engine, plan);
        }
        let slots = wetdem::experiment::scene::gpu_slots_for(&scene);
        let mut got = [0u64; 2];
        for (k, precision) in [Precision::F32, Precision::F64].into_iter().enumerate() {
            let ctx = if k == 0 { common::gpu_context() } else { common::gpu_context_f64() };
            let opts = GpuOptions { slots, precision, ..GpuOptions::default() };
            let mut gpu = GpuEngine::with_options(ctx, &st.engine, &opts).expect("GPU engine");
            gpu.run(steps).expect("GPU steps");
            let mut out = setup(&scene, &src).expect("setup").engine;
            gpu.download(&mut out);
            got[k] = digest(&out);
        }
        println!("(\"{name}\", {dry}, {steps}, {:#018x}, {:#018x}),", got[0], got[1]);
        if lavapipe && got != [f32_0, f64_0] {
            wrong.push(name);
        }
    }
    if !lavapipe {
        println!("not compared: the digests are lavapipe's, this adapter is another");
    }
    assert!(wrong.is_empty(), "these presets' GPU bits moved: {wrong:?}");
}
