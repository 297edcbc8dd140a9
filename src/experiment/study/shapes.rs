//! Which shape a curve y(N_r) has, by model comparison (docs/study.md, Statistics): five
//! shapes fitted by least squares to each run's own samples and ranked by Schwarz's
//! criterion (BIC) with the noise estimated from the replicas,
//!
//! | shape | y | parameters |
//! | --- | --- | --- |
//! | flat | `a` | 1 |
//! | line | `a + b x` | 2 |
//! | exponential | `a + b (e^(x/tau) - 1)`, `X/20 <= tau <= 2 X` | 3 |
//! | saturating | `a + b (1 - e^(-x/tau))`, `X/100 <= tau <= X/2` | 3 |
//! | logistic | `a + b / (1 + e^(-(x - x0)/s))`, `0 <= x0 <= X`, `X/100 <= s <= X/8` | 4 |
//!
//! with x the rotations since the first sample (wetting) and X the horizon. The bounds keep
//! the curved shapes curved over the horizon (an exponential of `tau` far beyond X is a line,
//! a saturating curve that has not levelled off by X/2 is still climbing), so each shape
//! is a distinct claim rather than a limit of another. `BIC = f RSS / sigma^2 + k ln(f n)`,
//! with `f` the share of a run's n samples that are independent (from its residuals'
//! autocorrelation, `RunFits::independent`). BIC rather than AIC: a simpler shape that is
//! true is chosen with a probability that goes to 1 as samples grow (AIC's 2 k leaves a
//! flat curve judged a line one time in twenty over three runs); runs are independent, so
//! a statement over several runs sums their BICs, each run with its own
//! parameters. A statement's shape is decided "yes" only when it beats every other shape
//! by `MARGIN` (and rises where the statement says growth), "no" when another beats it by
//! the margin, else "not decided".
//! Hand-written: two-parameter least squares inside a one- or two-dimensional search is
//! a few dozen lines; a nonlinear-fitting crate would bring more than it saves.

/// The shapes, in the order of their parameter counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    Flat,
    Line,
    Exponential,
    Saturating,
    Logistic,
}

pub const SHAPES: [Shape; 5] = [Shape::Flat, Shape::Line, Shape::Exponential, Shape::Saturating, Shape::Logistic];

/// The BIC difference a shape must win by (a Bayes factor of e; "positive evidence" from
/// 2 on, Kass and Raftery 1995).
pub const MARGIN: f64 = 2.0;

/// The noise floor: a count's rounding to an integer, variance 1/12, so that curves with
/// no spread at all (every replica the same) still rank by their parameter counts.
pub const NOISE_FLOOR: f64 = 1.0 / 12.0;

impl Shape {
    pub fn name(self) -> &'static str {
        match self {
            Shape::Flat => "flat",
            Shape::Line => "line",
            Shape::Exponential => "exponential",
            Shape::Saturating => "saturating",
            Shape::Logistic => "logistic",
        }
    }

    pub fn parameters(self) -> usize {
        match self {
            Shape::Flat => 1,
            Shape::Line => 2,
            Shape::Exponential | Shape::Saturating => 3,
            Shape::Logistic => 4,
        }
    }

    /// The basis g(x) of `a + b g(x)` at nonlinear parameters `p` (tau, or (x0, s)).
    fn basis(self, x: f64, p: (f64, f64)) -> f64 {
        match self {
            Shape::Flat => 0.0,
            Shape::Line => x,
            Shape::Exponential => (x / p.0).exp_m1(),
            Shape::Saturating => -(-x / p.0).exp_m1(),
            Shape::Logistic => 1.0 / (1.0 + (-(x - p.0) / p.1).exp()),
        }
    }
}

/// One shape fitted to one curve.
#[derive(Debug, Clone, Copy)]
pub struct Fit {
    pub shape: Shape,
    pub a: f64,
    /// the amplitude (the slope for the line): positive where the curve rises
    pub b: f64,
    /// tau, or (x0, s) for the logistic
    pub p: (f64, f64),
    pub rss: f64,
    pub n: usize,
}

impl Fit {
    /// Schwarz's criterion: `RSS / sigma^2` counted over `independent` of every sample
    /// (the effective share, `RunFits::independent`), plus the parameters times the log of
    /// the effective number of samples.
    pub fn bic(&self, sigma2: f64, independent: f64) -> f64 {
        let n_eff = (self.n as f64 * independent).max(2.0);
        self.rss / sigma2 * independent + self.shape.parameters() as f64 * n_eff.ln()
    }

    pub fn rises(&self) -> bool {
        self.shape != Shape::Flat && self.b > 0.0
    }

    /// Where a levelling shape has made 90 % of its rise (x since the first sample):
    /// `tau ln 10`, `x0 + s ln 9`; None for the others.
    pub fn levels_at(&self) -> Option<f64> {
        match self.shape {
            Shape::Saturating => Some(self.p.0 * 10f64.ln()),
            Shape::Logistic => Some(self.p.0 + self.p.1 * 9f64.ln()),
            _ => None,
        }
    }

    pub fn value(&self, x: f64) -> f64 {
        self.a + self.b * self.shape.basis(x, self.p)
    }
}

/// `y = a + b g` by least squares for fixed g: (a, b, RSS).
fn linear_in(g: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let n = y.len() as f64;
    let (mg, my) = (g.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sgg: f64 = g.iter().map(|v| (v - mg) * (v - mg)).sum();
    let sgy: f64 = g.iter().zip(y).map(|(u, v)| (u - mg) * (v - my)).sum();
    let b = if sgg > 0.0 { sgy / sgg } else { 0.0 };
    let a = my - b * mg;
    let rss = g.iter().zip(y).map(|(u, v)| (v - a - b * u).powi(2)).sum();
    (a, b, rss)
}

fn fit_at(shape: Shape, x: &[f64], y: &[f64], p: (f64, f64)) -> Fit {
    let g: Vec<f64> = x.iter().map(|&v| shape.basis(v, p)).collect();
    let (a, b, rss) = linear_in(&g, y);
    Fit { shape, a, b, p, rss, n: y.len() }
}

/// The least-squares `a, b` and, on a log grid refined by golden sections, `t` in
/// [lo, hi] of `fit(t)`.
fn search_1d(lo: f64, hi: f64, fit: impl Fn(f64) -> Fit) -> Fit {
    let (l0, l1) = (lo.ln(), hi.ln());
    let m = 32;
    let at = |k: usize| (l0 + (l1 - l0) * k as f64 / m as f64).exp();
    let best = (0..=m).min_by(|&i, &j| fit(at(i)).rss.total_cmp(&fit(at(j)).rss)).unwrap_or(0);
    let (mut a, mut b) = (at(best.saturating_sub(1)).ln(), at((best + 1).min(m)).ln());
    let g = 0.618_033_988_749_895;
    for _ in 0..40 {
        let (u, v) = (b - g * (b - a), a + g * (b - a));
        if fit(u.exp()).rss < fit(v.exp()).rss {
            b = v;
        } else {
            a = u;
        }
    }
    let mid = fit((0.5 * (a + b)).exp());
    let edge = fit(at(best));
    if edge.rss < mid.rss {
        edge
    } else {
        mid
    }
}

/// One shape fitted to `(x, y)`, x from 0 (the first sample) to the horizon.
pub fn fit(shape: Shape, x: &[f64], y: &[f64]) -> Fit {
    let horizon = x.iter().cloned().fold(0.0, f64::max).max(1e-9);
    match shape {
        Shape::Flat | Shape::Line => fit_at(shape, x, y, (0.0, 0.0)),
        Shape::Exponential => search_1d(horizon / 20.0, 2.0 * horizon, |t| fit_at(shape, x, y, (t, 0.0))),
        Shape::Saturating => search_1d(horizon / 100.0, horizon / 2.0, |t| fit_at(shape, x, y, (t, 0.0))),
        Shape::Logistic => {
            // The midpoint on a grid, the width searched at each; then both refined once more
            // about the best.
            let (slo, shi) = (horizon / 100.0, horizon / 8.0);
            let width = |x0: f64| search_1d(slo, shi, |s| fit_at(shape, x, y, (x0, s)));
            let m = 32;
            let coarse = (0..=m).map(|k| width(horizon * k as f64 / m as f64)).min_by(|p, q| p.rss.total_cmp(&q.rss));
            let best = coarse.map(|b| {
                let step = horizon / m as f64;
                let (mut lo, mut hi) = ((b.p.0 - step).max(0.0), (b.p.0 + step).min(horizon));
                let g = 0.618_033_988_749_895;
                for _ in 0..30 {
                    let (u, v) = (hi - g * (hi - lo), lo + g * (hi - lo));
                    if width(u).rss < width(v).rss {
                        hi = v;
                    } else {
                        lo = u;
                    }
                }
                let fine = width(0.5 * (lo + hi));
                if fine.rss < b.rss {
                    fine
                } else {
                    b
                }
            });
            best.unwrap_or_else(|| fit_at(Shape::Flat, x, y, (0.0, 0.0)))
        }
    }
}

/// Every shape fitted to one run's curve, with the noise variance its BICs use.
#[derive(Debug, Clone)]
pub struct RunFits {
    pub fits: [Fit; 5],
    pub sigma2: f64,
    /// the share of the samples that count as independent: `(1 - rho) / (1 + rho)` for
    /// the lag-one autocorrelation `rho` of the most flexible fit's residuals (a granule's
    /// N_g wanders: neighbouring samples' deviations are not independent draws, and
    /// counting each as one would overstate the evidence by the samples' number)
    pub independent: f64,
}

impl RunFits {
    /// The five fits of `(x, y)` (x shifted to start at 0); the noise is `sigma2` (from
    /// the replicas) where given, else the most flexible shape's residual variance
    /// `RSS / (n - 4)`, either floored at `NOISE_FLOOR`.
    pub fn new(x: &[f64], y: &[f64], sigma2: Option<f64>) -> RunFits {
        let x0 = x.first().copied().unwrap_or(0.0);
        let xs: Vec<f64> = x.iter().map(|v| v - x0).collect();
        let fits = SHAPES.map(|s| fit(s, &xs, y));
        let own = fits[4].rss / (y.len() as f64 - 4.0).max(1.0);
        let e: Vec<f64> = xs.iter().zip(y).map(|(u, v)| v - fits[4].value(*u)).collect();
        let ee: f64 = e.iter().map(|v| v * v).sum();
        let lag: f64 = e.windows(2).map(|w| w[0] * w[1]).sum();
        // At most 0.98 (a 1/99 share): a residual that is one long excursion still counts
        // as one sample in a hundred rather than none.
        let rho = if ee > 0.0 { (lag / ee).clamp(0.0, 0.98) } else { 0.0 };
        RunFits { fits, sigma2: sigma2.unwrap_or(own).max(NOISE_FLOOR), independent: (1.0 - rho) / (1.0 + rho) }
    }

    pub fn bic(&self, s: Shape) -> f64 {
        self.get(s).bic(self.sigma2, self.independent)
    }

    pub fn get(&self, s: Shape) -> &Fit {
        &self.fits[SHAPES.iter().position(|&t| t == s).unwrap_or(0)]
    }

    /// The shape of least BIC.
    pub fn best(&self) -> Shape {
        SHAPES.into_iter().min_by(|a, b| self.bic(*a).total_cmp(&self.bic(*b))).unwrap_or(Shape::Flat)
    }
}

/// The pooled noise variance of a group's curves: the replicas' variance about their mean
/// at each sample, averaged over the samples they share; None for one replica.
pub fn replica_noise(curves: &[Vec<f64>]) -> Option<f64> {
    let n = curves.iter().map(Vec::len).min()?;
    if curves.len() < 2 || n == 0 {
        return None;
    }
    let r = curves.len() as f64;
    let var: f64 = (0..n)
        .map(|k| {
            let m = curves.iter().map(|c| c[k]).sum::<f64>() / r;
            curves.iter().map(|c| (c[k] - m).powi(2)).sum::<f64>() / (r - 1.0)
        })
        .sum::<f64>()
        / n as f64;
    Some(var)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Yes,
    No,
    Undecided,
}

impl Verdict {
    pub fn as_option(self) -> Option<bool> {
        match self {
            Verdict::Yes => Some(true),
            Verdict::No => Some(false),
            Verdict::Undecided => None,
        }
    }
}

/// A statement's judgement over several runs: the summed BIC of each shape, the verdict
/// and a line saying why.
#[derive(Debug, Clone)]
pub struct Judgement {
    pub verdict: Verdict,
    pub bic: [f64; 5],
    pub text: String,
}

/// Judge "the curves have one of the shapes `stated`" (and rise, where `rising`) over
/// `runs`: the stated shape of least summed BIC against the best other one; "yes" where
/// it wins by `MARGIN` (and rises in most runs), "no" where another wins by it (or it
/// falls in most), else "not decided".
pub fn judge(stated: &[Shape], rising: bool, runs: &[RunFits]) -> Judgement {
    let bic = SHAPES.map(|s| runs.iter().map(|r| r.bic(s)).sum::<f64>());
    if runs.is_empty() {
        return Judgement { verdict: Verdict::Undecided, bic, text: "no runs".into() };
    }
    let pick = |inside: bool| {
        SHAPES
            .iter()
            .zip(bic)
            .filter(|(s, _)| stated.contains(s) == inside)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(s, v)| (*s, v))
    };
    let (Some((mine, a_mine)), Some((other, a_other))) = (pick(true), pick(false)) else {
        return Judgement { verdict: Verdict::Undecided, bic, text: "the statement names every shape or none".into() };
    };
    let falling = runs.iter().filter(|r| !r.get(mine).rises()).count();
    let d = a_other - a_mine;
    // Where the statement says growth, the stated shape must rise in most runs.
    let verdict = if d >= MARGIN && (!rising || 2 * falling < runs.len()) {
        Verdict::Yes
    } else if d <= -MARGIN || (rising && d >= MARGIN && 2 * falling > runs.len()) {
        Verdict::No
    } else {
        Verdict::Undecided
    };
    let noise = (runs.iter().map(|r| r.sigma2).sum::<f64>() / runs.len() as f64).sqrt();
    let lead = if d >= 0.0 {
        format!("{} ahead of {} by ΔBIC {:.1}", mine.name(), other.name(), d)
    } else {
        format!("{} ahead of {} by ΔBIC {:.1}", other.name(), mine.name(), -d)
    };
    let fall = if rising && falling > 0 { format!(", the {} falls in {falling}", mine.name()) } else { String::new() };
    let text = format!("{lead} over {} run(s) (noise σ {noise:.2}){fall}", runs.len());
    Judgement { verdict, bic, text }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each shape fitted to its own noiseless curve recovers its parameters.
    #[test]
    fn fits_recover_their_own_curves() {
        let x: Vec<f64> = (0..=100).map(|i| 0.5 * i as f64).collect();
        let cases = [
            (Shape::Line, 100.0, 2.0, (0.0, 0.0)),
            (Shape::Exponential, 100.0, 100.0, (40.0, 0.0)),
            (Shape::Saturating, 100.0, 90.0, (6.0, 0.0)),
            (Shape::Logistic, 100.0, 90.0, (20.0, 3.0)),
        ];
        for (s, a, b, p) in cases {
            let y: Vec<f64> = x.iter().map(|&v| a + b * s.basis(v, p)).collect();
            let f = fit(s, &x, &y);
            let rel = |u: f64, v: f64| (u - v).abs() / v.abs().max(1.0);
            // Bounded by the searches' last brackets: the logistic's midpoint, 30 golden
            // sections of two grid steps (2 X/32 = 3.1), 3.1 * 0.618^30 = 1.7e-6, 9e-8 of
            // x0 = 20; each tau or width, 40 sections of two log-grid steps (at most
            // 2 ln(100)/32 = 0.29), 0.29 * 0.618^40 = 1.3e-9 relative; a and b follow
            // linearly. Measured: 8e-9 at most (the logistic), RSS 1.6e-11.
            assert!(rel(f.a, a) < 1e-6 && rel(f.b, b) < 1e-6, "{s:?}: {f:?}");
            assert!(rel(f.p.0, p.0) < 1e-6 && rel(f.p.1, p.1) < 1e-6, "{s:?}: {f:?}");
            assert!(f.rss < 1e-8, "{s:?}: {f:?}");
        }
    }
}
