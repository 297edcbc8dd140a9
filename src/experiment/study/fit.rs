//! Least-squares fits of a growth curve y(x): a line `a + b x`, an exponential
//! `A (exp(k x) - c)` (c = 0 for N_g, which starts at its seed; c = 1 for the cumulative
//! counts, which start at 0), and where the growth levels off. Both fits have two
//! parameters, so their residuals compare fairly. And the statistics over replicas: the
//! mean with its standard error, and a line's slope with its 95 % interval (Student's t).
//! Hand-written: two normal equations, a one-dimensional search and a table of 30 t
//! quantiles are less than a dependency.

/// `y = a + b x`: (a, b, RMS residual).
pub fn linear(x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let n = x.len() as f64;
    if x.len() < 2 {
        return (y.first().copied().unwrap_or(0.0), 0.0, 0.0);
    }
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let a = my - b * mx;
    (a, b, rms(x, y, |v| a + b * v))
}

fn rms(x: &[f64], y: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    (x.iter().zip(y).map(|(u, v)| (v - f(*u)).powi(2)).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

/// `y = A (exp(k x) - c)` with k > 0: (A, k, RMS residual). For each k, A is the linear
/// least-squares amplitude; k is found on a log grid over (0, 20/x_max] and refined by
/// golden sections.
pub fn exponential(x: &[f64], y: &[f64], c: f64) -> (f64, f64, f64) {
    let xmax = x.iter().cloned().fold(0.0, f64::max).max(1e-12);
    let fit = |k: f64| {
        let f: Vec<f64> = x.iter().map(|v| (k * v).exp() - c).collect();
        let ff: f64 = f.iter().map(|v| v * v).sum();
        let a = if ff > 0.0 { f.iter().zip(y).map(|(u, v)| u * v).sum::<f64>() / ff } else { 0.0 };
        let r = (f.iter().zip(y).map(|(u, v)| (v - a * u).powi(2)).sum::<f64>() / x.len().max(1) as f64).sqrt();
        (a, r)
    };
    let grid: Vec<f64> = (0..=60).map(|i| 1e-4 * 10f64.powf(i as f64 / 12.0) * 20.0 / xmax / 1e1).collect();
    let best = grid.iter().cloned().min_by(|a, b| fit(*a).1.total_cmp(&fit(*b).1)).unwrap_or(1.0);
    let (mut lo, mut hi) = (best / 1.25, best * 1.25);
    let g = 0.618_033_988_749_895;
    for _ in 0..60 {
        let (m1, m2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if fit(m1).1 < fit(m2).1 {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let k = 0.5 * (lo + hi);
    let (a, r) = fit(k);
    (a, k, r)
}

/// The mean of `v` and its standard error `s / sqrt(n)` (NaN for fewer than two values).
pub fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n.max(1.0);
    if v.len() < 2 {
        return (mean, f64::NAN);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Student's t at 97.5 % (the half-width factor of a two-sided 95 % interval) for `df`
/// degrees of freedom: the table to 30, then its normal limit with the first correction
/// (`1.96 + 2.4/df`, within 0.3 % there).
pub fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
        2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => T[df - 1],
        _ => 1.96 + 2.4 / df as f64,
    }
}

/// A least-squares slope with its standard error and 95 % interval.
#[derive(Debug, Clone, Copy)]
pub struct Slope {
    pub b: f64,
    pub se: f64,
    pub lo: f64,
    pub hi: f64,
    /// points fitted
    pub n: usize,
}

impl Slope {
    /// Whether the interval excludes zero with the sign of `sign` (+1 or -1).
    pub fn decides(&self, sign: f64) -> bool {
        if sign > 0.0 {
            self.lo > 0.0
        } else {
            self.hi < 0.0
        }
    }
}

/// The slope of `y` on `x` over every point (each replica its own point), its standard
/// error `sqrt(RSS/(n-2) / Sxx)` and `b +- t975(n-2) se`; infinite interval with fewer than
/// three points.
pub fn slope_interval(x: &[f64], y: &[f64]) -> Slope {
    let n = x.len();
    let (a, b, _) = linear(x, y);
    let mx = x.iter().sum::<f64>() / n.max(1) as f64;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let rss: f64 = x.iter().zip(y).map(|(u, v)| (v - a - b * u).powi(2)).sum();
    let se = if n > 2 && sxx > 0.0 { (rss / (n - 2) as f64 / sxx).sqrt() } else { f64::INFINITY };
    let half = t975(n.saturating_sub(2)) * se;
    Slope { b, se, lo: b - half, hi: b + half, n }
}

/// The first x at which y has made 90 % of its whole gain, if the last fifth of the
/// horizon or more adds less than the remaining 10 % (the curve levels off); None when it
/// grows to the end or does not grow.
pub fn levels_off(x: &[f64], y: &[f64]) -> Option<f64> {
    let (y0, y1) = (*y.first()?, *y.last()?);
    let gain = y1 - y0;
    if gain <= 0.0 {
        return None;
    }
    let at = x.iter().zip(y).find(|(_, v)| **v - y0 >= 0.9 * gain).map(|(u, _)| *u)?;
    (at <= 0.8 * x.last()?).then_some(at)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_recover_their_own_curves() {
        let x: Vec<f64> = (0..=50).map(|i| i as f64).collect();
        let line: Vec<f64> = x.iter().map(|v| 100.0 + 2.0 * v).collect();
        let (a, b, r) = linear(&x, &line);
        assert!((a - 100.0).abs() < 1e-9 && (b - 2.0).abs() < 1e-12 && r < 1e-9);
        let growth: Vec<f64> = x.iter().map(|v| 100.0 * (0.014 * v).exp()).collect();
        let (a, k, r) = exponential(&x, &growth, 0.0);
        assert!((a - 100.0).abs() < 1e-4 && (k - 0.014).abs() < 1e-7 && r < 1e-4, "{a} {k} {r}");
        assert!(r < linear(&x, &growth).2);
        let accreted: Vec<f64> = x.iter().map(|v| 5.0 * ((0.05 * v).exp() - 1.0)).collect();
        let (a, k, _) = exponential(&x, &accreted, 1.0);
        assert!((a - 5.0).abs() < 1e-3 && (k - 0.05).abs() < 1e-6, "{a} {k}");
        let plateau: Vec<f64> = x.iter().map(|v| 100.0 + 100.0 * (1.0 - (-v / 8.0).exp())).collect();
        let at = levels_off(&x, &plateau).unwrap();
        assert!((at - 19.0).abs() <= 1.0, "{at}");
        assert_eq!(levels_off(&x, &line), None);
    }

    /// The interval's arithmetic on a case done by hand: y = (1, 3, 2, 4) at x = (1, 2, 3,
    /// 4): b = 0.8, RSS = 1.8, Sxx = 5, se = sqrt(0.9/5) = 0.4243, t(2) = 4.303, so
    /// 0.8 +- 1.826 includes zero; the mean and standard error of (1, 3, 2, 4): 2.5 and
    /// sqrt(1.6667/4) = 0.6455.
    #[test]
    fn intervals_by_hand() {
        let s = slope_interval(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]);
        assert!((s.b - 0.8).abs() < 1e-12 && (s.se - 0.424_264).abs() < 1e-6, "{s:?}");
        assert!((s.hi - s.lo - 2.0 * 4.303 * s.se).abs() < 1e-9 && !s.decides(1.0));
        let (m, se) = mean_se(&[1.0, 3.0, 2.0, 4.0]);
        assert!((m - 2.5).abs() < 1e-12 && (se - 0.645_497).abs() < 1e-6);
        assert!(slope_interval(&[1.0, 2.0, 3.0, 4.0], &[1.0, 2.0, 3.1, 4.0]).decides(1.0));
        assert!((t975(40) - 2.021).abs() < 0.01);
    }
}
