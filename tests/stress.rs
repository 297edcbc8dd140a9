//! The fast part of `wetdem stress` (docs/stability.md), on small beds: the start-up
//! refusal sits on the safe side of the measured stability boundary, extreme scenes end
//! as a run, a refusal or an unstable stop (never NaN with exit 0), and a wet drum
//! keeps its liquid over a long run.

use std::path::Path;
use wetdem::model::laws::Viscous;
use wetdem::tools::bench::prepare_overridden;
use wetdem::tools::stress::{dt_sweep, extreme_scenes, run_extreme, soak, unsafe_rows};

fn repo(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// Velocity Verlet on a packed bed: every dt the start-up check lets through runs 150
/// collision times without NaN, escape or a tenfold energy peak, for the three viscous
/// treatments; and the check is not vacuous: some refused dt does blow up (t_col/1.6,
/// where docs/model.md 6's spring limit alone would allow it, is measured unstable).
#[test]
fn refusal_is_on_the_safe_side_of_the_measured_boundary() {
    let sets = ["bed.count=300", "bed.granule=20", "bed.free_wet=40", "bed.settle_rotations=0.2"].map(String::from);
    let pr = prepare_overridden(&repo("configs/quick.toml"), &sets, 2).unwrap();
    let mut rows = Vec::new();
    for v in [Viscous::Explicit, Viscous::Exponential, Viscous::Split] {
        rows.extend(dt_sweep(&pr, v, &[1.6, 2.0, 3.0, 10.0], 150, 2));
    }
    for r in &rows {
        println!(
            "{:?} t_col/{}: refused {} failure {:?}",
            r.viscous,
            r.steps_per_collision,
            r.refused.is_some(),
            r.failure
        );
    }
    assert!(unsafe_rows(&rows).is_empty(), "an allowed dt failed");
    assert!(rows.iter().filter(|r| r.steps_per_collision == 10.0).all(|r| r.stable() && r.refused.is_none()));
    assert!(rows.iter().any(|r| r.refused.is_some() && !r.stable()), "no refused dt failed: the sweep is too short");
}

/// Size ratio 10, Fr 1e-3 and 2, all wet, a packed drum, 40 % initial overlaps and a
/// wet pair at a 1e-12 m gap: each runs to a finite state, or is refused or stopped
/// with a message.
#[test]
fn extreme_scenes_run_or_refuse_never_nan() {
    let dir = std::env::temp_dir().join(format!("wetdem-test-extremes-{}", std::process::id()));
    for (name, what, text, sets) in extreme_scenes(0.3) {
        let r = run_extreme(&name, &what, &text, &sets, &dir, 2);
        println!("{name}: {} {}", r.outcome, r.message);
        assert!(["ran", "refused", "unstable"].contains(&r.outcome.as_str()), "{name}: {} {}", r.outcome, r.message);
        assert!(!r.message.is_empty(), "{name}: no message");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A small wet drum over 4e4 steps: the liquid in bonds and films stays equal to the
/// total (drift below 1e-12: sums of ~1e3 terms in f64 lose ~1e-14 each), bonds keep
/// forming and breaking, nothing goes unstable.
#[test]
fn soak_keeps_liquid_and_stays_finite() {
    let sets = ["bed.count=200", "bed.granule=20", "bed.free_wet=40", "bed.settle_rotations=0.2"].map(String::from);
    let pr = prepare_overridden(&repo("configs/quick.toml"), &sets, 1).unwrap();
    let s = soak(&pr, 40_000, 20, 1).unwrap();
    assert_eq!(s.len(), 20);
    for x in &s {
        assert!(x.liquid_drift < 1e-12, "step {}: drift {}", x.step, x.liquid_drift);
        assert!(x.kinetic.is_finite());
    }
    assert!(s.iter().any(|x| x.bonds > 0));
}
