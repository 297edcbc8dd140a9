// The lubrication sub-model (src/model/laws/lubrication.rs), paper eqs. (8)-(10),
// docs/model.md 5: c_lub = F_v / v_n.
fn lubrication_coefficient(rg: real, viscosity: real, delta: real, delta0: real) -> real {
    return 1.5 * 3.14159265358979 * rg * rg * viscosity / (max(delta, 0.0) + delta0);
}
