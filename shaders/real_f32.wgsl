// The kernels' real type and the few functions whose f64 form the hardware lacks: the
// f32 prelude (every adapter). Prepended to laws.wgsl; real_f64.wgsl is its f64 twin.

alias real = f32;

fn r_exp(x: real) -> real {
    return exp(x);
}

fn r_cbrt(x: real) -> real {
    return pow(x, 1.0 / 3.0);
}

// 1 - exp(-x), x >= 0: by its series below x = 0.01 (the series' error there is x^3/24
// relative, 4e-8, below f32's rounding), where 1 - exp(-x) would cancel.
fn one_minus_exp_neg(x: real) -> real {
    if (x < 0.01) {
        return x * (1.0 - x * (0.5 - x / 6.0));
    }
    return 1.0 - exp(-x);
}
