//! The study's shape verdicts (src/experiment/study/shapes.rs) go every way: synthetic
//! curves of each shape, three replicas with noise, judged yes for their own shape, no
//! for the others and not decided where the noise hides the difference; random curves of
//! random parameters never judged the wrong way; and the report built from records
//! (`wetdem study --records`) that says no to a flat granule and to one that saturates.

use wetdem::experiment::study::shapes::{judge, replica_noise, RunFits, Shape, Verdict};

const X: f64 = 50.0;

/// xorshift64* with Box-Muller: reproducible Gaussian noise.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

fn xs() -> Vec<f64> {
    (0..=500).map(|i| X * i as f64 / 500.0).collect()
}

/// Three replicas of `f` with white noise of `sigma`, fitted with the replicas' noise as
/// the report fits them.
fn replicas(f: impl Fn(f64) -> f64, sigma: f64, noise: &mut Noise) -> Vec<RunFits> {
    let x = xs();
    let curves: Vec<Vec<f64>> = (0..3).map(|_| x.iter().map(|&v| f(v) + sigma * noise.gauss()).collect()).collect();
    let s2 = replica_noise(&curves);
    curves.iter().map(|y| RunFits::new(&x, y, s2)).collect()
}

fn curve(shape: Shape) -> Box<dyn Fn(f64) -> f64> {
    match shape {
        Shape::Flat => Box::new(|_| 100.0),
        Shape::Line => Box::new(|x| 100.0 + 2.0 * x),
        Shape::Exponential => Box::new(|x| 100.0 * (x / 25.0).exp()),
        Shape::Saturating => Box::new(|x| 200.0 - 100.0 * (-x / 6.0).exp()),
        Shape::Logistic => Box::new(|x| 100.0 + 100.0 / (1.0 + (-(x - 20.0) / 3.0).exp())),
    }
}

const ALL: [Shape; 5] = [Shape::Flat, Shape::Line, Shape::Exponential, Shape::Saturating, Shape::Logistic];

/// With noise of 5 particles on a rise of 100, each shape is judged yes for itself and no
/// for every other (the statements' rising condition holds: every curve but the flat
/// rises).
#[test]
fn each_shape_is_yes_for_itself_and_no_for_the_others() {
    let mut noise = Noise(0x9E37_79B9_7F4A_7C15);
    for truth in ALL {
        let runs = replicas(curve(truth), 5.0, &mut noise);
        for stated in ALL {
            let j = judge(&[stated], false, &runs);
            let want = if stated == truth { Verdict::Yes } else { Verdict::No };
            assert_eq!(j.verdict, want, "{truth:?} curves, stated {stated:?}: {}", j.text);
        }
        // The growth statements: rising lines are "nearly linear"; the flat one is not.
        let lin = judge(&[Shape::Line], true, &runs).verdict;
        assert_eq!(lin, if truth == Shape::Line { Verdict::Yes } else { Verdict::No }, "{truth:?}");
        let levels = judge(&[Shape::Saturating, Shape::Logistic], true, &runs).verdict;
        let want = if matches!(truth, Shape::Saturating | Shape::Logistic) { Verdict::Yes } else { Verdict::No };
        assert_eq!(levels, want, "{truth:?}");
    }
}

/// A falling line is a line, but not growth: "nearly linear" (which says the granule
/// grows) is no for it.
#[test]
fn a_falling_line_is_not_linear_growth() {
    let runs = replicas(|x| 150.0 - 1.0 * x, 3.0, &mut Noise(7));
    assert_eq!(judge(&[Shape::Line], false, &runs).verdict, Verdict::Yes);
    assert_eq!(judge(&[Shape::Line], true, &runs).verdict, Verdict::No);
}

/// Between a slope the noise hides and one it does not, the verdict passes through "not
/// decided": lines of slope b under the same noise of 20 (the same draws for every b),
/// from b = 0, judged no (flat wins), through the band where the line's gain in chi^2 over
/// flat, 3 b^2 Sxx / sigma^2 (Sxx = 501 X^2 / 12), is within the margin of the BIC's
/// penalty for its extra parameter, 3 ln 501 = 18.6 (b about 0.15), to yes; and once yes,
/// never no again.
#[test]
fn the_verdict_moves_through_not_decided_as_a_slope_grows() {
    let verdicts: Vec<Verdict> = (0..=40)
        .map(|k| {
            let b = 0.01 * k as f64;
            judge(&[Shape::Line], true, &replicas(|x| 100.0 + b * x, 20.0, &mut Noise(42))).verdict
        })
        .collect();
    println!("{verdicts:?}");
    assert_eq!(verdicts[0], Verdict::No);
    assert_eq!(verdicts[40], Verdict::Yes);
    assert!(verdicts.contains(&Verdict::Undecided), "{verdicts:?}");
    let first_yes = verdicts.iter().position(|v| *v == Verdict::Yes).unwrap_or(0);
    assert!(verdicts[first_yes..].iter().all(|v| *v != Verdict::No), "{verdicts:?}");
}

/// Random curves of random parameters, shapes and noise that the tests above never drew,
/// and some of no fitted shape at all: a verdict of "yes" is never given to a shape the
/// curve does not have, nor "no" to the one it has.
#[test]
fn random_curves_are_never_judged_the_wrong_way() {
    let mut g = Noise(0xD1B5_4A32_D192_ED03);
    let (mut yes, mut decided) = (0, 0);
    for case in 0..60 {
        let truth = ALL[case % 5];
        let u = |g: &mut Noise, a: f64, b: f64| a + (b - a) * g.uniform();
        let amp = u(&mut g, 50.0, 150.0);
        let y0 = u(&mut g, 50.0, 150.0);
        let f: Box<dyn Fn(f64) -> f64> = match truth {
            Shape::Flat => Box::new(move |_| y0),
            Shape::Line => Box::new(move |x| y0 + amp * x / X),
            Shape::Exponential => {
                let tau = u(&mut g, X / 5.0, X);
                Box::new(move |x| y0 + amp * (x / tau).exp_m1() / (X / tau).exp_m1())
            }
            Shape::Saturating => {
                let tau = u(&mut g, X / 25.0, X / 5.0);
                Box::new(move |x| y0 + amp * -(-x / tau).exp_m1())
            }
            Shape::Logistic => {
                let (x0, s) = (u(&mut g, 0.3 * X, 0.6 * X), u(&mut g, X / 40.0, X / 12.0));
                Box::new(move |x| y0 + amp / (1.0 + (-(x - x0) / s).exp()))
            }
        };
        let sigma = u(&mut g, 1.0, 15.0);
        let runs = replicas(f, sigma, &mut g);
        for stated in ALL {
            let v = judge(&[stated], false, &runs).verdict;
            if stated == truth {
                assert_ne!(v, Verdict::No, "case {case}: {truth:?} judged not itself (sigma {sigma:.1})");
                yes += (v == Verdict::Yes) as u32;
            } else {
                assert_ne!(v, Verdict::Yes, "case {case}: {truth:?} judged {stated:?} (sigma {sigma:.1})");
            }
            decided += (v != Verdict::Undecided) as u32;
        }
    }
    // Every curve's shape is distinct over the horizon (the ranges above) and its noise at
    // most 15 on a rise of at least 50: each of the 300 verdicts is decided, and each curve
    // is yes for its own shape (measured: all of them).
    assert!(yes == 60 && decided == 300, "{yes} of 60 yes for their own shape, {decided} of 300 decided");
}

/// Curves of no fitted shape: a square root (concave, never levelling), a ramp that stops
/// dead at 20 rotations, x^1.5. None is a line; the ramp levels off; the square root and the
/// power are not judged levelling off or a line.
#[test]
fn shapes_outside_the_family() {
    let mut g = Noise(11);
    let sqrt = replicas(|x| 100.0 + 15.0 * x.sqrt(), 3.0, &mut g);
    let ramp = replicas(|x| 100.0 + 5.0 * x.min(20.0), 3.0, &mut g);
    let power = replicas(|x| 100.0 + 0.3 * x.powf(1.5), 3.0, &mut g);
    for (name, runs) in [("sqrt", &sqrt), ("ramp", &ramp), ("power", &power)] {
        assert_ne!(judge(&[Shape::Line], true, runs).verdict, Verdict::Yes, "{name}");
    }
    assert_eq!(judge(&[Shape::Saturating, Shape::Logistic], true, &ramp).verdict, Verdict::Yes);
    assert_ne!(judge(&[Shape::Saturating, Shape::Logistic], true, &power).verdict, Verdict::Yes);
}

/// The report itself, from records as `wetdem study --records` reads them: the quick
/// study's six runs given granule curves that are flat at 100 (nothing accreted, nothing
/// eroded), and then ones that grow to 190 in two rotations and stay there: "nearly linear
/// for alpha = 1" is no for both (the flat shape wins, then the saturating), and erosion
/// with no erosion at all is not "linear".
#[test]
fn the_report_says_no_to_a_flat_and_to_a_saturating_granule() {
    let study = wetdem::experiment::study::load_study(std::path::Path::new("configs/study/quick.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("wetdem-verdicts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    type Curve = fn(f64, u32) -> f64;
    let flat: Curve = |_, _| 100.0;
    // a replica's wobble of a particle or two, as a granule's border gives
    let saturating: Curve = |x, k| (190.0 - 90.0 * (-x / 0.5).exp() + ((k * 7) % 3) as f64).round();
    for (name, f) in [("flat", flat), ("saturating", saturating)] {
        let mut csv = String::from("run,bed.size_ratio,replica,seed,rotations,n_g,accreted,eroded,bonds,free_wet\n");
        for r in &study.runs {
            for k in 0..=80u32 {
                let x = 0.1 * k as f64;
                let n_g = if k == 0 { 100.0 } else { f(x, k + r.replica) };
                csv.push_str(&format!("{},{},{},{},{x},{n_g},{},0,0,0\n", r.name, 1.0, r.replica, r.seed, n_g - 100.0));
            }
        }
        let path = dir.join(format!("{name}.csv"));
        std::fs::write(&path, csv).unwrap();
        let md = wetdem::experiment::study::report::write_records(&study, &path, &dir.join(name)).unwrap();
        let row =
            |what: &str| md.lines().find(|l| l.starts_with(&format!("| {what} |"))).unwrap_or_default().to_string();
        assert!(
            row("nearly linear for alpha = 1").ends_with("| **no** |"),
            "{name}: {}",
            row("nearly linear for alpha = 1")
        );
        assert!(row("cumulative erosion grows about linearly with N_r").ends_with("| **no** |"), "{name}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
