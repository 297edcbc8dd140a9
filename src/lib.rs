//! wetdem: DEM of wet granular media in a rotating drum.
//!
//! The physics contract is `docs/model.md`; the scene and output interface `docs/scene.md`.
//! Four layers, each a folder (docs/architecture.md):
//!
//! - [`model`]: the force laws as pure functions, the drum, the stability rules;
//! - [`engine`]: the CPU reference engine and the GPU engine behind one interface;
//! - [`experiment`]: the scene, the bed and its granules, the run, the study, the outputs;
//! - [`tools`]: the benchmark and the stress test.

pub mod engine;
pub mod experiment;
pub mod model;
pub mod tools;

#[cfg(test)]
mod layers {
    /// docs/architecture.md: a layer uses only the ones above it (model, engine,
    /// experiment, tools): no code line of a layer names a layer below it.
    #[test]
    fn a_layer_uses_only_the_ones_above_it() {
        let layers = ["model", "engine", "experiment", "tools"];
        for (k, layer) in layers.iter().enumerate() {
            let mut files = vec![std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src").join(layer)];
            while let Some(p) = files.pop() {
                if p.is_dir() {
                    files.extend(std::fs::read_dir(&p).unwrap().map(|e| e.unwrap().path()));
                    continue;
                }
                let text = std::fs::read_to_string(&p).unwrap();
                for (n, line) in text.lines().enumerate() {
                    let code = line.trim_start();
                    if code.starts_with("//") {
                        continue;
                    }
                    for below in &layers[k + 1..] {
                        let name = format!("crate::{below}");
                        assert!(!code.contains(&name), "{}:{}: {layer} uses {below}: {line}", p.display(), n + 1);
                    }
                }
            }
        }
    }
}
