//! What the benches share: a scene's bed settled and wetted once, kept between runs.

use wetdem::experiment::scene;

/// The scene's engine after settling and wetting (as `wetdem run` would), from the cache
/// in `target/cpu_step-beds/` (or the folder `BEDS` names; postcard of the engine's
/// state) when its key (the scene file and the overrides) matches; 2 threads.
pub fn settled(path: &str, sets: &[String]) -> wetdem::engine::cpu::CpuEngine {
    // The scene and the cache from the package root, wherever the bench binary is started.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = &root.join(path).to_string_lossy().into_owned();
    let (sc, src) = scene::load_scene(std::path::Path::new(path), sets).expect("benchmark scene");
    let mut st = wetdem::experiment::run::setup(&sc, &src).expect("setup");
    let e = &mut st.engine;
    e.set_threads(2);
    e.set_reorder_steps(sc.numerics.reorder_steps);
    let text = std::fs::read_to_string(path).expect("scene file") + &sets.join("\n");
    let key = text.bytes().fold(0xcbf29ce484222325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100000001b3));
    let dir = std::env::var("BEDS").unwrap_or(root.join("target/cpu_step-beds").to_string_lossy().into_owned());
    let cache = std::path::Path::new(&dir).join(format!("{key:016x}.bin"));
    if let Some(state) = std::fs::read(&cache).ok().and_then(|b| postcard::from_bytes(&b).ok()) {
        e.restore(state).expect("cached bed");
        return st.engine;
    }
    let settle = st.bed.as_ref().map(|b| b.settle_steps).unwrap_or(0);
    e.run(settle).expect("settle");
    if let Some(b) = &st.bed {
        wetdem::experiment::run::wet_bed(e, b);
    }
    e.run(500).expect("warm-up");
    std::fs::create_dir_all(&dir).expect("cache folder");
    let tmp = cache.with_extension("tmp");
    std::fs::write(&tmp, postcard::to_stdvec(&e.snapshot()).expect("encode")).expect("write cache");
    std::fs::rename(&tmp, &cache).expect("rename cache");
    st.engine
}
