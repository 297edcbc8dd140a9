//! The GPU lists' rows sized by the bed (docs/gpu.md, Rows): each particle's row has room
//! for as many neighbours as can be within its reach, so that a sphere five or ten times
//! the smallest, among small ones, fits as the smallest do.
//!
//! The bound: a pair is listed while its centres are within `R_i + R_j + skin`. Every
//! neighbour j, whatever its size, holds a ball of the smallest radius `r` touching its
//! surface where it faces i; those balls are disjoint and lie in the shell between `R_i`
//! and `R_i + 2 r + skin`, so they are at most the densest packing (0.7405) of that
//! shell's volume: `B(R) = 0.7405 ((R + 2 r + skin)^3 - R^3) / r^3` neighbours. A
//! smallest particle's row has `k` slots (`numerics.gpu_slots`, by default its own bound,
//! 29 at the default skin of 0.2 d_min), and every other row `k B(R) / B(r)`. Bonds kept
//! past the skin use the slack between the bound and what beds hold (about two thirds of
//! it in a dense bed); a row that still runs out stops the run saying which `gpu_slots`
//! holds it.

/// The densest packing of equal spheres (Kepler): pi / sqrt(18).
const DENSEST: f64 = 0.740_480_489_693_061;

/// `B(R)` of the module's bound over `r^3`, for a sphere of radius `radius` among spheres
/// of the smallest radius `r`, skin `skin` (m).
fn bound_volume(radius: f64, r: f64, skin: f64) -> f64 {
    (radius + 2.0 * r + skin).powi(3) - radius.powi(3)
}

/// The default slots of a smallest particle's row for a skin of `skin_fraction` of the
/// smallest diameter: its packing bound, rounded up (29 at 0.2; the rows were 32 for every
/// particle before they were sized by the bed).
pub fn smallest_row(skin_fraction: f64) -> u32 {
    let r = 1.0;
    (DENSEST * bound_volume(r, r, 2.0 * r * skin_fraction) / (r * r * r)).ceil().max(8.0) as u32
}

/// Each particle's row width: `k` slots for the smallest, the others in proportion to
/// their packing bound (at least 8), for radii `radii` and a skin of `skin` (m).
pub fn row_widths(radii: &[f64], skin: f64, k: u32) -> Vec<u32> {
    let r = radii.iter().cloned().fold(f64::INFINITY, f64::min);
    let unit = bound_volume(r, r, skin);
    radii
        .iter()
        .map(|&radius| {
            let w = k as f64 * bound_volume(radius, r, skin) / unit;
            // The smallest particles' rows are `k` exactly (no rounding up of k * 1).
            if radius == r {
                k
            } else {
                (w - 1e-9 * w).ceil().max(8.0) as u32
            }
        })
        .collect()
}

/// The rows' first slots, by the particles' index, from `first` on, and one more entry
/// (the end of the last row).
pub fn row_starts(widths: &[u32], first: u32) -> Vec<u32> {
    let mut starts = Vec::with_capacity(widths.len() + 1);
    let mut at = first;
    starts.push(at);
    for &w in widths {
        at += w;
        starts.push(at);
    }
    starts
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/gpu.md's figures: 29 slots a monodisperse particle at the default skin; the
    /// paper's three size classes (d, (1 + alpha)/2 d, alpha d in equal volumes, so
    /// counts in 1 : 1/c^3 ratios) at 29 slots the smallest: alpha 3 rows of 29, 59 and 99,
    /// mean 34.5; alpha 5 (99, 213) mean 32.9; alpha 10 (248, 687) mean 31.0 slots a
    /// particle, where a fixed width of 64 overflowed from alpha 5 on.
    #[test]
    fn rows_grow_with_the_radius_as_the_packing_bound() {
        assert_eq!(smallest_row(0.2), 29);
        let d = 1e-5;
        let skin = 0.2 * d;
        for (alpha, widths, mean) in [
            (1.0, [29, 29, 29], 29.0),
            (3.0, [29, 59, 99], 34.5),
            (5.0, [29, 99, 213], 32.9),
            (10.0, [29, 248, 687], 31.0),
        ] {
            let c = [1.0, 0.5 * (1.0 + alpha), alpha];
            let radii: Vec<f64> = c.iter().map(|x| 0.5 * d * x).collect();
            let w = row_widths(&radii, skin, 29);
            assert_eq!(w, widths, "alpha {alpha}");
            let counts: Vec<f64> = c.iter().map(|x| 1.0 / (x * x * x)).collect();
            let m: f64 = w.iter().zip(&counts).map(|(&w, n)| w as f64 * n).sum::<f64>() / counts.iter().sum::<f64>();
            assert!((m - mean).abs() < 0.05, "alpha {alpha}: mean {m}");
        }
        assert_eq!(row_starts(&[3, 5, 2], 10), vec![10, 13, 18, 20]);
    }
}
