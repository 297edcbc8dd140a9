//! The line `a + b x` by least squares (the rates; the curves' shapes are `shapes`), and
//! the statistics over replicas: the mean with its standard error, and a line's slope with
//! its 95 % interval (Student's t). Hand-written: two normal equations and a table of 30 t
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_recovers_its_own_curve() {
        let x: Vec<f64> = (0..=50).map(|i| i as f64).collect();
        let line: Vec<f64> = x.iter().map(|v| 100.0 + 2.0 * v).collect();
        let (a, b, r) = linear(&x, &line);
        assert!((a - 100.0).abs() < 1e-9 && (b - 2.0).abs() < 1e-12 && r < 1e-9);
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
