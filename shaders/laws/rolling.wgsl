// The rolling sub-model's tags (src/model/laws/rolling.rs). The epsd torque itself is not
// in the kernels yet: it needs a history word per contact that the lists do not carry, so
// the host refuses a rolling scene on the GPU by name (src/engine/gpu/build.rs
// unsupported_law).
const ROLLING_NONE: u32 = 0u;
const ROLLING_EPSD: u32 = 1u;
