//! Drums from meshes (docs/model.md 8b): the built-in 48-facet drum written as triangles
//! (each facet split on a diagonal, the end caps as fans) against the built-in one, contact
//! by contact and over a run; the patches of a drum with lifters; the inside test.
mod common;

use common::*;
use glam::DVec3;
use std::sync::Arc;
use wetdem::engine::cpu::Particles;
use wetdem::experiment::scene::{Liquid, Material};
use wetdem::model::drum::{Drum, WallContact};
use wetdem::model::laws::{self, LawParams, Viscous};
use wetdem::model::mesh::{self, Mesh};

const D: f64 = 0.02;
const L: f64 = 0.016;

fn both(omega: f64, reach: f64) -> (Drum, Drum) {
    let built = Drum::new(D, L, 48, omega);
    let m = Mesh::new("faceted", &mesh::faceted_drum(D, L, 48), reach).unwrap();
    assert_eq!(m.patches, 50, "48 facets and two end caps");
    (built.clone(), Drum::from_mesh(Arc::new(m), D, L, omega))
}

/// Centres near the walls where the triangles meet: on facet edges, on the facets'
/// diagonals, at the end caps (near their centres, where the fan's triangles meet, and at
/// their rims), and in the corners of cap and mantle.
fn probes(rng: &mut Rng, d: &Drum, radius: f64) -> Vec<DVec3> {
    let (a, h) = (d.apothem, 0.5 * L);
    let step = d.facet_angle;
    let mut out = Vec::new();
    for _ in 0..4000 {
        let k = (rng.next_f64() * 48.0).floor();
        let kind = (rng.next_f64() * 5.0) as u32;
        let depth = a - radius * rng.range(0.3, 1.2);
        let (ang, y) = match kind {
            // a facet edge
            0 => (k * step + rng.range(-0.05, 0.05) * step, rng.range(-0.8, 0.8) * h),
            // the diagonal from (edge k, +h) to (edge k + 1, -h): angle and y together
            1 => {
                let u = rng.next_f64();
                ((k + u) * step, h * (1.0 - 2.0 * u))
            }
            // a cap near its centre
            2 => {
                let rho = radius * rng.range(0.0, 3.0);
                let ang = rng.range(0.0, std::f64::consts::TAU);
                let y = (h - radius * rng.range(0.3, 1.2)) * if rng.next_f64() < 0.5 { 1.0 } else { -1.0 };
                out.push(DVec3::new(rho * ang.cos(), y, -rho * ang.sin()));
                continue;
            }
            // a corner of cap and mantle, near an edge
            3 => (
                k * step + rng.range(-0.5, 0.5) * step,
                (h - radius * rng.range(0.3, 1.2)) * rng.range(-1.0, 1.0).signum(),
            ),
            // anywhere in the mantle
            _ => (rng.range(0.0, std::f64::consts::TAU), rng.range(-h, h)),
        };
        out.push(DVec3::new(
            depth * ang.cos() / (0.5 * step).cos().max(0.9),
            y,
            -depth * ang.sin() / (0.5 * step).cos().max(0.9),
        ));
    }
    out
}

fn sorted(c: &[WallContact]) -> Vec<WallContact> {
    let mut v = c.to_vec();
    v.sort_by_key(|w| w.wall);
    v
}

/// The same walls, normals and gaps at every probe and phase, to rounding: both compute the
/// nearest point of the same rectangle or plane by different arithmetic (the built-in in the
/// lab frame from the facet's angle, the mesh in the drum frame from its corners), each a
/// few roundings of quantities of size D, so 1e-12 D on a gap and 1e-12 on a unit normal
/// leaves three orders for their sums.
#[test]
fn the_built_in_drum_and_its_stl_touch_the_same_walls() {
    let radius = 1e-3;
    let (built, meshed) = both(0.0, 1.1 * radius);
    let mut rng = Rng(7);
    let (mut seen, mut multiple) = (0, 0);
    for round in 0..6 {
        let phase = if round == 0 { 0.0 } else { rng.range(0.0, std::f64::consts::TAU) };
        let (pb, pm) = (built.pose(phase), meshed.pose(phase));
        for p0 in probes(&mut rng, &built, radius) {
            // The probe is in the drum frame: turn it to the lab at this phase.
            let (s, c) = phase.sin_cos();
            let p = DVec3::new(p0.x * c + p0.z * s, p0.y, -p0.x * s + p0.z * c);
            let mut a = [WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
            let mut b = a;
            let (na, nb) = (built.contacts(p, radius, &pb, &mut a), meshed.contacts(p, radius, &pm, &mut b));
            assert_eq!(na, nb, "phase {phase}, centre {p0:?} (drum frame): {:?} against {:?}", &a[..na], &b[..nb]);
            for (x, y) in sorted(&a[..na]).iter().zip(sorted(&b[..nb])) {
                assert_eq!(x.wall, y.wall, "centre {p0:?}");
                assert!((x.delta - y.delta).abs() < 1e-12 * D, "centre {p0:?}: gap {} against {}", x.delta, y.delta);
                assert!((x.n - y.n).length() < 1e-12, "centre {p0:?}: normal {} against {}", x.n, y.n);
            }
            seen += na;
            multiple += (na > 1) as usize;
        }
    }
    println!("{seen} contacts, {multiple} centres touching two walls or more");
    assert!(seen > 15_000 && multiple > 2_000, "{seen} contacts, {multiple} with two or more");
}

/// Particles dropped onto edges, diagonals and end caps of the turning drum follow the same
/// trajectories in the built-in drum and in its STL to rounding over 30 000 steps (1.3 s,
/// 1.5 turns at 7 rad/s). Rounding is what the two differ by, and a bed's motion
/// amplifies any difference exponentially, so the measure is the built-in drum against
/// itself from positions one bit off: the mesh's trajectories must never part further than
/// ten times that (measured: at most 0.7 times it, 1e-15 m at 5000 steps, 1e-6 m at the
/// end against 7e-5), and stay within 1e-12 D for the first 5000 steps (measured 1.4e-15 m).
#[test]
fn the_built_in_drum_and_its_stl_give_the_same_trajectories() {
    let radius = 8e-4;
    let (built, meshed) = both(7.0, 1.1 * radius);
    let mut p = Particles::default();
    let (a, h, step) = (built.apothem, 0.5 * L, built.facet_angle);
    let mut rng = Rng(11);
    for k in 0..12 {
        let ang = match k % 3 {
            0 => (k as f64 * 4.0) * step,                  // on an edge
            1 => (k as f64 * 4.0 + 0.5) * step,            // on a diagonal's middle
            _ => (k as f64 * 4.0 + rng.next_f64()) * step, // anywhere
        };
        let y = match k % 4 {
            0 => h - 1.05 * radius,  // against the +y cap
            1 => -h + 1.05 * radius, // against the -y cap
            _ => rng.range(-0.5, 0.5) * h,
        };
        let rho = a - 1.3 * radius;
        p.push(DVec3::new(rho * ang.cos(), y, -rho * ang.sin()), rng.vec(0.05), DVec3::ZERO, radius, false);
    }
    // The quick scene's dashpots (restitution about 0.5): the spheres settle onto the walls
    // and ride them instead of bouncing about (a billiard, whose chaos would amplify any
    // rounding).
    let m = Material { kn: 100.0, kt: 80.0, gamma_n: 4e-3, gamma_t: 4e-3, ..Material::default() };
    let dt = laws::collision_time(laws::sphere_mass(DENSITY, radius), 100.0) / 30.0;
    let prm = LawParams::new(&m, &Liquid::default(), 2.0 * radius, dt, Viscous::Explicit, DVec3::new(0.0, -9.81, 0.0));
    let start = p.pos.clone();
    // The built-in drum again from positions one rounding off (the last bit of each
    // coordinate): how far rounding alone carries these trajectories apart.
    let mut q = p.clone();
    for x in &mut q.pos {
        *x = DVec3::new(f64::from_bits(x.x.to_bits() ^ 1), x.y, f64::from_bits(x.z.to_bits() ^ 1));
    }
    let mut eb = engine(p.clone(), prm.clone(), Some(built.clone()));
    let mut ep = engine(q, prm.clone(), Some(built));
    let mut em = engine(p, prm, Some(meshed));
    let by_id =
        |e: &wetdem::engine::cpu::CpuEngine| -> Vec<DVec3> { e.index_of_id().iter().map(|&i| e.p.pos[i]).collect() };
    let apart = |a: &[DVec3], b: &[DVec3]| a.iter().zip(b).map(|(x, y)| (*x - *y).length()).fold(0.0, f64::max);
    let (mut walls, mut early, mut ratio) = (0, 0.0f64, 0.0f64);
    for block in 0..30 {
        for e in [&mut eb, &mut ep, &mut em] {
            e.run(1000).unwrap();
        }
        walls += (0..eb.len()).map(|i| eb.wall_springs(i).len()).sum::<usize>();
        let (xb, xp, xm) = (by_id(&eb), by_id(&ep), by_id(&em));
        let (dm, dp) = (apart(&xb, &xm), apart(&xb, &xp));
        println!("step {}: mesh {dm:.2e} m, rounding {dp:.2e} m", 1000 * (block + 1));
        if block < 5 {
            early = early.max(dm);
        }
        ratio = ratio.max(dm / dp.max(1e-300));
    }
    let moved = apart(&by_id(&eb), &start);
    println!("{walls} wall contacts seen; moved up to {moved:e} m");
    assert!(early < 1e-12 * D, "trajectories apart by {early:e} m within 5000 steps");
    assert!(ratio < 10.0, "the mesh's trajectories part up to {ratio:.1} times as far as a one-bit perturbation's");
    assert!(walls > 200, "the spheres must ride the walls ({walls} contacts seen)");
    assert!(moved > 2.0 * radius, "the spheres must roll over the walls (moved {moved:e} m)");
}

/// configs/meshes/lifters-4mm.stl (60 section corners: 48 facet corners less the four
/// under the bars, and each bar's four): the mantle's 48 chords are one patch each (they
/// meet in concave edges), each bar's three faces one patch (joined through its two convex
/// ridges), each end cap's fan one: 54. A sphere on a bar's ridge is pushed once; in the
/// corner of a bar's foot, twice. The inside test against the section's own geometry:
/// within the circle less the bars' trapezoids, between the caps.
#[test]
fn a_lifter_drum_has_its_patches_and_its_inside() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/meshes/lifters-4mm.stl");
    let m = Mesh::from_stl(std::path::Path::new(path), 1.0, 1.1e-3).unwrap();
    assert_eq!((m.tris.len(), m.patches), (240, 54));
    let (r, h, hw, lift): (f64, f64, f64, f64) = (0.02, 0.012, 0.0015, 0.004);
    let foot = (hw / r).asin();
    let mut out = [WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
    // The bar at angle 0 (x > 0, z = 0): its inner face at x = r - lift (inside the foot's
    // angle), its ridges at z = +-(r - lift) tan(0.7 foot).
    let s_in = (r - lift) * (0.7 * foot).tan();
    let ridge = DVec3::new(r - lift, 0.0, s_in);
    let radius = 5e-4;
    // Centre beyond the ridge diagonally, overlapping it: one contact, the bar's.
    let p = ridge + DVec3::new(-0.7, 0.0, 0.7).normalize() * 0.9 * radius;
    assert_eq!(m.contacts(p, radius, &mut out), 1, "on the ridge: {:?}", &out[..1]);
    // On the inner face: one; in the foot's corner (against the side and the mantle): two.
    assert_eq!(m.contacts(DVec3::new(r - lift - 0.9 * radius, 0.0, 0.0), radius, &mut out), 1);
    let foot_pt = DVec3::new((r * r - hw * hw).sqrt(), 0.0, hw);
    let corner = foot_pt + DVec3::new(-0.7 * radius, 0.0, 0.5 * radius);
    assert_eq!(m.contacts(corner, radius, &mut out), 2, "in the foot's corner: {:?}", &out[..2]);
    assert_ne!(out[0].wall, out[1].wall);
    // Inside: the circle (chords: within the inscribed circle), between the caps, outside
    // every bar's trapezoid (away from its boundary by a margin, where the test is exact).
    let mut rng = Rng(3);
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..20_000 {
        let p = DVec3::new(rng.range(-0.021, 0.021), rng.range(-0.013, 0.013), rng.range(-0.021, 0.021));
        let rho = (p.x * p.x + p.z * p.z).sqrt();
        let ang = (-p.z).atan2(p.x);
        let near_bar = (0..4).any(|k| {
            let c = k as f64 * std::f64::consts::FRAC_PI_2;
            let rel = (ang - c + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            rel.abs() < foot + 0.01 && rho > r - lift - 1e-4
        });
        let apothem = r * (std::f64::consts::PI / 48.0).cos();
        let clear_in = rho < apothem - 1e-4 && p.y.abs() < h - 1e-4 && !near_bar;
        let clear_out = rho > r + 1e-4 || p.y.abs() > h + 1e-4;
        if clear_in {
            assert!(m.inside(p), "{p:?} should be inside");
            inside += 1;
        } else if clear_out {
            assert!(!m.inside(p), "{p:?} should be outside");
            outside += 1;
        }
    }
    assert!(inside > 8000 && outside > 3000, "{inside} inside, {outside} outside");
}

/// A particle's kept triangles (`NearCache`, the CPU engine's) give exactly the contacts of
/// its cell's full list, bit for bit and in order, along random walks near the walls of a
/// fine mesh (400 facets) and of the lifter drum: steps from 1 um to 0.3 mm, so that walks
/// cross their margins (0.1-0.9 mm) at every pace, spheres from a fifth of the reach to the
/// largest. (With the margin taken as the whole reach it fails.)
#[test]
fn kept_triangles_give_the_same_contacts() {
    let lifters = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/meshes/lifters-4mm.stl");
    let meshes = [
        Mesh::new("fine", &mesh::faceted_drum(0.02, 0.016, 400), 1.1e-3).unwrap(),
        Mesh::from_stl(std::path::Path::new(lifters), 0.5, 1.1e-3).unwrap(),
    ];
    let mut rng = Rng(5);
    let (mut contacts, mut refills) = (0usize, 0usize);
    for m in &meshes {
        let r_wall = 0.5 * (m.radius + m.radius * (std::f64::consts::PI / 48.0).cos());
        for _ in 0..200 {
            let radius = rng.range(0.2e-3, 1e-3);
            let mut kept = wetdem::model::mesh::NearCache::default();
            let ang = rng.range(0.0, std::f64::consts::TAU);
            let mut p =
                DVec3::new((r_wall - radius) * ang.cos(), rng.range(-0.7, 0.7) * 0.008, (r_wall - radius) * ang.sin());
            for _ in 0..200 {
                // Steps from 1 um to 0.3 mm (log-uniform), kept in a band along the wall.
                let size = 1e-6 * 300.0f64.powf(rng.next_f64());
                p += rng.vec(size);
                let rho = (p.x * p.x + p.z * p.z).sqrt();
                let band = rho.clamp(r_wall - 1.5 * radius, r_wall - 0.5 * radius);
                p = DVec3::new(p.x * band / rho, p.y.clamp(-0.0075, 0.0075), p.z * band / rho);
                let mut a = [WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
                let mut b = a;
                let before = format!("{kept:?}");
                let na = m.contacts_near(p, radius, &mut kept, &mut a);
                refills += (format!("{kept:?}") != before) as usize;
                let nb = m.contacts(p, radius, &mut b);
                assert_eq!(na, nb, "{} at {p:?}", m.source);
                for (x, y) in a[..na].iter().zip(&b[..nb]) {
                    assert!(x.wall == y.wall && x.n == y.n && x.delta.to_bits() == y.delta.to_bits());
                }
                contacts += na;
            }
        }
    }
    println!("{contacts} contacts, {refills} refills in 80 000 steps");
    assert!(contacts > 20_000 && refills > 1_000 && refills < 40_000, "{contacts} contacts, {refills} refills");
}
