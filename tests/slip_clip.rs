//! The slip clip of docs/model.md 3 (revised) at the engine level: the dry 5000-particle drum
//! of the LIGGGHTS comparison (configs/bench/dry-5k.toml) at Table 1's dt = 1e-7 s, where
//! the slip reset without the clip turned the settled bed into a gas of spinning
//! particles (measured before the clip, same state, 20 000 steps: 24 pair contacts and
//! 7.1e-12 J of rotational energy with explicit dashpots; 98 contacts and 2.1e-12 J with
//! kt = 80 N/m and exponential dashpots). With the clip both stay a bed: ~1000 contacts,
//! 3.5e-14 J (LIGGGHTS 3.8 on the same drum: about 730 contacts, 3.8e-14 J).
//! The bounds sit between the two regimes with a factor of about 2 (contacts) and 10
//! (energy) to each side, so the chaos of one bed does not decide the outcome.

use std::path::Path;
use wetdem::model::laws::Viscous;
use wetdem::tools::bench::prepare_overridden;

#[test]
fn settled_dry_drum_stays_a_bed_at_table1_dt() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/bench/dry-5k.toml");
    let mut pr = prepare_overridden(&path, &[], 2).unwrap();
    let kt_default = pr.scene.material.kt;
    for (kt, viscous) in [(kt_default, Viscous::Explicit), (80.0, Viscous::Exponential)] {
        pr.scene.material.kt = kt;
        let mut e = pr.engine_at(1e-7, viscous, pr.scene.numerics.skin, 10, None, 2);
        e.run(20_000).unwrap();
        let rot = e.energy_without_springs().rotational;
        println!("kt {kt} N/m, {viscous:?}: {} pair contacts, rotational energy {rot:.2e} J", e.contacts());
        assert!(e.contacts() > 500, "kt {kt}, {viscous:?}: only {} contacts: the bed turned into a gas", e.contacts());
        assert!(rot < 3e-13, "kt {kt}, {viscous:?}: rotational energy {rot:e} J: the spins heat up");
    }
}
