//! Tools around the engines: the benchmark (run time against error), the stress test
//! (stability against dt) and its long-horizon check.

pub mod bench;
pub mod horizon;
pub mod stress;
