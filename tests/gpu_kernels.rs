//! The GPU's binning, prefix sum, neighbour lists and forces against the CPU engine on
//! random configurations (issue 3's kernel tests; the force laws alone are in
//! tests/gpu_laws.rs). The inputs are made f32-exact first, so that the comparison is of
//! the kernels' arithmetic, not of the rounding of the state.
mod common;

use common::*;
use glam::DVec3;
use wetdem::engine::cpu::{CpuEngine, Particles};
use wetdem::engine::gpu::engine::{GpuEngine, GpuOptions, Precision};

fn f32_exact(v: DVec3) -> DVec3 {
    v.as_vec3().as_dvec3()
}

/// `n` dry spheres of radius `r` to `ratio r` at random in a box, no drum. Crowded: half
/// of them in a corner an eighth of the box (cells of 10-20 particles), the rest spread
/// out (mostly empty cells). Positions and radii are f32-exact.
fn random_bed(n: usize, ratio: f64, crowded: bool, seed: u64) -> CpuEngine {
    let mut rng = Rng(seed);
    let r = 5e-4;
    // About 3 neighbours a particle in the spread-out part, 20 in the corner.
    let box_ = 2.5 * 0.5 * (1.0 + ratio) * r * (n as f64).cbrt();
    let mut p = Particles::default();
    for i in 0..n {
        let b = if crowded && i % 2 == 0 { 0.5 * box_ } else { box_ };
        let x = DVec3::new(rng.range(0.0, b), rng.range(0.0, b), rng.range(0.0, b));
        p.push(f32_exact(x), DVec3::ZERO, DVec3::ZERO, rng.range(r, ratio * r) as f32 as f64, false);
    }
    CpuEngine::new(p, params(1e-7), None, &wetdem::engine::EngineConfig::new(DENSITY, 0.09, 1e-4))
}

/// Cells, prefix sum and lists after one GPU build, against the CPU's list of the same
/// state. The GPU decides `|r_j - r_i| < R_i + R_j + skin` in f32: pairs within a
/// relative 1e-5 of the cutoff (f32 rounds the squared distances to 1e-7) may fall
/// either way and are left out of the comparison; every other pair must be in both
/// lists or in neither. Each GPU pair must be in both its rows.
#[test]
fn gpu_binning_and_lists_equal_the_cpu_lists() {
    let ctx = gpu_context();
    let mut ctx = Some(ctx);
    for (k, (ratio, crowded)) in [(1.0, false), (3.0, false), (3.0, true), (5.0, true)].into_iter().enumerate() {
        let e = random_bed(1500, ratio, crowded, 40 + k as u64);
        let mut g = GpuEngine::new(ctx.take().unwrap(), &e, 64).unwrap();
        g.forces_now();
        let n = e.len();

        // Binning: a counting sort of the particles by cell.
        let (origin, cell, dims, start, items) = g.cells();
        let ncell = (dims[0] * dims[1] * dims[2]) as usize;
        assert_eq!(start[0], 0);
        assert_eq!(start[ncell] as usize, n);
        assert!(start.windows(2).all(|w| w[0] <= w[1]), "cell starts must rise");
        let mut seen = vec![false; n];
        let (mut empty, mut crowded_cells, mut checked) = (0, 0, 0);
        for c in 0..ncell {
            let (a, b) = (start[c] as usize, start[c + 1] as usize);
            empty += (a == b) as usize;
            crowded_cells += (b - a >= 8) as usize;
            for &i in &items[a..b] {
                assert!(!seen[i as usize], "particle {i} binned twice");
                seen[i as usize] = true;
                // The particle's cell in f64, unless within rounding of a cell face.
                let u = (e.p.pos[i as usize] - origin) / cell;
                if [u.x, u.y, u.z].iter().all(|x| (x - x.round()).abs() > 1e-5) {
                    let q = u.floor().as_uvec3().min(glam::UVec3::new(dims[0] - 1, dims[1] - 1, dims[2] - 1));
                    assert_eq!(((q.z * dims[1] + q.y) * dims[0] + q.x) as usize, c, "particle {i}");
                    checked += 1;
                }
            }
        }
        assert!(seen.iter().all(|&s| s), "every particle binned once");
        assert!(checked > n * 9 / 10);

        // Lists, as sets.
        let gpu_pairs = g.pairs();
        assert!(gpu_pairs.iter().all(|&(_, rows)| rows == 2), "a pair missing from one of its rows");
        let skin = e.skin();
        let ambiguous = |(i, j): (u32, u32)| {
            let (i, j) = (i as usize, j as usize);
            let cut = e.p.radius[i] + e.p.radius[j] + skin;
            ((e.p.pos[j] - e.p.pos[i]).length_squared() / (cut * cut) - 1.0).abs() < 1e-5
        };
        let gpu: Vec<(u32, u32)> = gpu_pairs.iter().map(|&(p, _)| p).filter(|&p| !ambiguous(p)).collect();
        let cpu: Vec<(u32, u32)> = {
            let mut v: Vec<(u32, u32)> = e.list.pairs().into_iter().filter(|&p| !ambiguous(p)).collect();
            v.sort_unstable();
            v
        };
        println!(
            "size ratio {ratio}, crowded {crowded}: {} cells ({empty} empty, {crowded_cells} with 8 or more), {} pairs, {} ambiguous",
            ncell,
            cpu.len(),
            gpu_pairs.len() - gpu.len()
        );
        assert!(empty > 0 && cpu.len() > n, "the configuration must have empty cells and pairs");
        assert_eq!(gpu, cpu, "size ratio {ratio}, crowded {crowded}");
        ctx = Some(g.ctx);
    }
}

/// Make the state f32-exact and recompute the CPU's forces of it.
fn exact_state(mut e: CpuEngine) -> CpuEngine {
    for i in 0..e.len() {
        e.p.pos[i] = f32_exact(e.p.pos[i]);
        e.p.vel[i] = f32_exact(e.p.vel[i]);
        e.p.omega[i] = f32_exact(e.p.omega[i]);
    }
    e
}

/// Forces and torques of the GPU (f32) against the CPU (f64) on the same f32-exact state:
/// a wet turning drum (contacts with tangential springs, bonds stretched to all gaps up
/// to rupture, wall contacts on facets and end plates), a colliding wet and dry cluster
/// (no gravity, no walls) and a bonded pair pulled half way to rupture. The bound, derived for f32: the centre difference `r_j - r_i` of two f32
/// positions is rounded to eps of the positions' magnitude |r| (exact only when the two
/// lie within a factor 2 of each other in every component), so a gap, and with it a
/// spring force, is known to about `kn 4 eps |r|` (eps = 1.2e-7; |r| up to 8 mm in the
/// drum: 3.8e-7 N at kn 100 N/m), while the rest of a pair's arithmetic carries a few eps
/// of the force itself. So each particle's force must be within 1e-5 of the
/// configuration's largest force, or of `kn 4 eps |r|_max / 1e-5` where that is larger (a
/// factor of ~100 over one gap's rounding, for the ~10 terms summed; docs/gpu.md,
/// Precision); torques alike, with the largest torque or that force times the largest
/// radius. Here the largest forces (capillary, 5e-4 N) lie below that floor: what the
/// test holds is the absolute error, 3.8e-7 N.
#[test]
fn gpu_forces_equal_the_cpu_forces() {
    let mut drum = wet_drum(400);
    drum.run(2000).unwrap();
    let mut cluster = colliding_cluster();
    cluster.run(1500).unwrap();
    // A bonded pair pulled apart, half way to rupture.
    let mut pulled = bond_pull().0;
    pulled.run(4000).unwrap();
    let mut ctx = Some(gpu_context());
    for (name, e) in [("wet drum", drum), ("cluster", cluster), ("pulled pair", pulled)] {
        let mut e = exact_state(e);
        // What the configuration holds: stretched bonds and wall contacts.
        let stretched = e
            .bonds()
            .iter()
            .filter(|&&(a, b)| {
                let (a, b) = (a as usize, b as usize);
                (e.p.pos[b] - e.p.pos[a]).length() > e.p.radius[a] + e.p.radius[b]
            })
            .count();
        let walls = (0..e.len()).filter(|&i| !e.wall_springs(i).is_empty()).count();
        let mut g = GpuEngine::new(ctx.take().unwrap(), &e, 32).unwrap();
        let opt = GpuOptions { slots: 32, precision: Precision::F64, ..Default::default() };
        let mut g64 = GpuEngine::with_options(gpu_context_f64(), &e, &opt).unwrap();
        e.recompute_forces();
        let (gf, gt) = g.forces_now();
        let (cf, ct) = e.forces();
        let fmax = cf.iter().map(|f| f.length()).fold(0.0, f64::max);
        let tmax = ct.iter().map(|t| t.length()).fold(0.0, f64::max);
        let rmax = e.p.radius.iter().cloned().fold(0.0, f64::max);
        let reach = e.p.pos.iter().map(|p| p.length()).fold(0.0, f64::max);
        let floor = 100.0 * 4.0 * f32::EPSILON as f64 * reach / 1e-5;
        let df = (0..e.len()).map(|i| (gf[i] - cf[i]).length()).fold(0.0, f64::max) / fmax.max(floor);
        let dt = (0..e.len()).map(|i| (gt[i] - ct[i]).length()).fold(0.0, f64::max) / tmax.max(floor * rmax);
        println!(
            "{name}: {} bonds ({stretched} stretched), {walls} particles on walls; largest force {fmax:.3e} N (floor {floor:.1e}); worst force {df:.2e}, torque {dt:.2e} of the scale",
            e.bonds().len()
        );
        assert!(df < 1e-5 && dt < 1e-5, "{name}: force {df:e}, torque {dt:e}");
        assert_eq!(g.bonds(), e.bonds(), "{name}: bonds");
        ctx = Some(g.ctx);
        // The f64 kernels on the same state hold the 1e-5 of the largest force
        // with no floor: their gap rounding, kn 4 eps |r| = 7e-16 N (eps = 2.2e-16), is
        // 1.4e-12 of the drum's largest force, some ten such terms a particle: held to 1e-11.

        let (hf, ht) = g64.forces_now();
        let hf_err = (0..e.len()).map(|i| (hf[i] - cf[i]).length()).fold(0.0, f64::max) / fmax;
        let ht_err = (0..e.len()).map(|i| (ht[i] - ct[i]).length()).fold(0.0, f64::max) / tmax.max(1e-300);
        println!("{name}, f64 kernels: worst force {hf_err:.2e}, torque {ht_err:.2e} of the largest");
        assert!(hf_err < 1e-11 && ht_err < 1e-11, "{name} (f64): force {hf_err:e}, torque {ht_err:e}");
        match name {
            "wet drum" => assert!(stretched > 10 && walls > 10, "the drum must have stretched bonds and wall contacts"),
            "pulled pair" => assert_eq!(stretched, 1, "the pair's bond must be stretched"),
            _ => {}
        }
    }
}
