//! The scenes built into the binary, so that `wetdem run`, `bench`, `stress` and
//! `study` work from any directory (an installed binary has no configs/ beside it).
//! Each is the text of the file of the same name under configs/.

/// (name, text): `quick` is configs/quick.toml, `bench/dry-5k` configs/bench/dry-5k.toml.
pub const PRESETS: &[(&str, &str)] = &[
    ("quick", include_str!("../../configs/quick.toml")),
    ("paper-mm", include_str!("../../configs/paper-mm.toml")),
    ("paper-table1", include_str!("../../configs/paper-table1.toml")),
    ("hertz-drum", include_str!("../../configs/hertz-drum.toml")),
    ("lifter-drum", include_str!("../../configs/lifter-drum.toml")),
    ("bench/cluster-5k", include_str!("../../configs/bench/cluster-5k.toml")),
    ("bench/dry-50k", include_str!("../../configs/bench/dry-50k.toml")),
    ("bench/dry-5k", include_str!("../../configs/bench/dry-5k.toml")),
    ("bench/wet-10um-5k", include_str!("../../configs/bench/wet-10um-5k.toml")),
    ("bench/wet-mm-5k", include_str!("../../configs/bench/wet-mm-5k.toml")),
    ("study/quick", include_str!("../../configs/study/quick.toml")),
    ("study/paper-mm", include_str!("../../configs/study/paper-mm.toml")),
    ("study/paper-table1", include_str!("../../configs/study/paper-table1.toml")),
    ("study/paper-table1-small", include_str!("../../configs/study/paper-table1-small.toml")),
    ("study/damping-mm", include_str!("../../configs/study/damping-mm.toml")),
    ("study/surface-tension-mm", include_str!("../../configs/study/surface-tension-mm.toml")),
];

/// A preset's text by name (with or without `configs/` and `.toml`).
pub fn preset(name: &str) -> Option<&'static str> {
    let n = name.strip_prefix("configs/").unwrap_or(name);
    let n = n.strip_suffix(".toml").unwrap_or(n);
    PRESETS.iter().find(|(k, _)| *k == n).map(|(_, t)| *t)
}

/// The names, for messages.
pub fn names() -> String {
    PRESETS.iter().map(|(k, _)| *k).collect::<Vec<_>>().join(", ")
}
