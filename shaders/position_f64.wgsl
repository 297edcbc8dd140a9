// The positions' real type, `preal`: f64 (adapters with SHADER_F64), under the f64 kernels
// and under the mixed ones, whose forces stay in f32 (`real`) while positions, the
// distances taken from them and the walls' geometry are f64: at the paper's 10 um scale a
// resting overlap (1.8e-13 m) is below f32's resolution of a position (docs/gpu.md).

alias preal = f64;
