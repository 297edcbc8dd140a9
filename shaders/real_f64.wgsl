// The kernels' real type, f64 (adapters with SHADER_F64), and the functions Vulkan's
// GLSL.std.450 has only in 16 and 32 bits (exp, pow), built here from f64 arithmetic.
// Prepended to laws.wgsl in place of real_f32.wgsl; tests/gpu_laws.rs holds the laws in
// this precision to the Rust ones.

alias real = f64;

// exp(x) = 2^k exp(r), r = x - k ln 2 with ln 2 in two parts (Cody-Waite), |r| <= ln2/2;
// exp(r) by its Taylor series to r^13/13!, whose remainder is below 4e-18 relative.
fn r_exp(x: real) -> real {
    let xc = clamp(x, -708.0, 709.0);
    let k = floor(xc * 1.4426950408889634 + 0.5);
    let r = (xc - k * 6.93147180369123816490e-01) - k * 1.90821492927058770002e-10;
    var p: real = 1.0 / 6227020800.0;
    p = p * r + 1.0 / 479001600.0;
    p = p * r + 1.0 / 39916800.0;
    p = p * r + 1.0 / 3628800.0;
    p = p * r + 1.0 / 362880.0;
    p = p * r + 1.0 / 40320.0;
    p = p * r + 1.0 / 5040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    return ldexp(p, i32(k));
}

// The cube root of x >= 0: f32's pow as the start, two Newton steps (each squares the
// relative error: 1e-7 -> 1e-14 -> below f64 rounding).
fn r_cbrt(x: real) -> real {
    if (x <= 0.0) {
        return 0.0;
    }
    var y = real(pow(f32(x), 1.0 / 3.0));
    y = y - (y * y * y - x) / (3.0 * y * y);
    y = y - (y * y * y - x) / (3.0 * y * y);
    return y;
}

// 1 - exp(-x), x >= 0: by its series to x^8 below x = 0.01 (remainder x^8/9! relative,
// below 3e-22), where 1 - exp(-x) would cancel.
fn one_minus_exp_neg(x: real) -> real {
    if (x < 0.01) {
        var p: real = -1.0 / 40320.0;
        p = p * x + 1.0 / 5040.0;
        p = p * x - 1.0 / 720.0;
        p = p * x + 1.0 / 120.0;
        p = p * x - 1.0 / 24.0;
        p = p * x + 1.0 / 6.0;
        p = p * x - 0.5;
        p = p * x + 1.0;
        return p * x;
    }
    return 1.0 - r_exp(-x);
}
