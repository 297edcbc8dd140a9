//! The GPU's law parameters and sub-model tags, Rust against WGSL: the step's source is
//! parsed with naga (the WGSL front end wgpu uses) in each precision, and its
//! `LawUniform` must have the Rust struct's members, in order, at the same offsets, with
//! the same size (`engine::gpu::layout::LawUniform<f32>` and `<f64>`, `repr(C)`); every
//! tag constant of the laws' WGSL (`NORMAL_HERTZ`, `CAPILLARY_WILLETT`, ...) must equal its
//! Rust enum's value. A member added, moved or renamed on one side alone fails it.

use wetdem::engine::gpu::layout::{LawUniform, STEP_SOURCE_F32, STEP_SOURCE_F64, STEP_SOURCE_MIXED};
use wetdem::model::laws::{CapillaryModel, DampingModel, NormalModel, RollingModel, TangentialModel, Viscous};

fn module(src: &str) -> naga::Module {
    naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("the step's WGSL does not parse: {}", e.emit_to_string(src)))
}

/// The WGSL struct `name`'s members (name, byte offset) and its size.
fn wgsl_struct(m: &naga::Module, name: &str) -> (Vec<(String, u32)>, u32) {
    for (_, ty) in m.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                return (members.iter().map(|mb| (mb.name.clone().unwrap_or_default(), mb.offset)).collect(), *span);
            }
        }
    }
    panic!("no struct {name} in the step's WGSL");
}

fn layout_of<T>() -> (Vec<(String, u32)>, u32) {
    let fields = LawUniform::<T>::FIELDS.iter().map(|s| s.to_string());
    let offsets = LawUniform::<T>::offsets().into_iter().map(|o| o as u32);
    (fields.zip(offsets).collect(), std::mem::size_of::<LawUniform<T>>() as u32)
}

#[test]
fn law_uniform_is_the_same_struct_in_rust_and_wgsl() {
    for (name, src, f64) in
        [("f32", STEP_SOURCE_F32, false), ("mixed", STEP_SOURCE_MIXED, true), ("f64", STEP_SOURCE_F64, true)]
    {
        let wgsl = wgsl_struct(&module(src), "LawUniform");
        let rust = if f64 { layout_of::<f64>() } else { layout_of::<f32>() };
        assert_eq!(wgsl, rust, "{name}: LawUniform (members and offsets, size) differ between WGSL and Rust");
        println!("{name}: {} members, {} bytes", rust.0.len(), rust.1);
    }
}

/// A module-level `const NAME: u32` of the WGSL.
fn wgsl_u32(m: &naga::Module, name: &str) -> u32 {
    for (_, c) in m.constants.iter() {
        if c.name.as_deref() == Some(name) {
            if let naga::Expression::Literal(naga::Literal::U32(v)) = m.global_expressions[c.init] {
                return v;
            }
            panic!("{name} is not a u32 literal");
        }
    }
    panic!("no constant {name} in the step's WGSL");
}

#[test]
fn every_tag_constant_matches_its_rust_enum() {
    let m = module(STEP_SOURCE_F32);
    let tags: [(&str, u32); 13] = [
        ("NORMAL_LINEAR", NormalModel::Linear as u32),
        ("NORMAL_HERTZ", NormalModel::Hertz as u32),
        ("DAMPING_DASHPOT", DampingModel::Dashpot as u32),
        ("DAMPING_RESTITUTION", DampingModel::Restitution as u32),
        ("TANGENTIAL_LINEAR", TangentialModel::Linear as u32),
        ("TANGENTIAL_MINDLIN", TangentialModel::Mindlin as u32),
        ("CAPILLARY_RICHEFEU", CapillaryModel::Richefeu as u32),
        ("CAPILLARY_WILLETT", CapillaryModel::Willett as u32),
        ("VISCOUS_EXPONENTIAL", wetdem::engine::gpu::layout::viscous_tag(Viscous::Exponential)),
        ("VISCOUS_EXPLICIT", wetdem::engine::gpu::layout::viscous_tag(Viscous::Explicit)),
        ("VISCOUS_SPLIT", wetdem::engine::gpu::layout::viscous_tag(Viscous::Split)),
        ("ROLLING_NONE", RollingModel::None as u32),
        ("ROLLING_EPSD", RollingModel::Epsd as u32),
    ];
    for (name, rust) in tags {
        assert_eq!(wgsl_u32(&m, name), rust, "{name}: WGSL and Rust disagree");
    }
}
