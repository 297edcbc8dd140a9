// The positions' real type, `preal`: f32 (the f32 kernels). Put before the real prelude;
// position_f64.wgsl is its twin for the f64 and the mixed kernels.

alias preal = f32;
