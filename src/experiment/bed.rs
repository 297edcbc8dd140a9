//! Bed generation (docs/model.md 9): size classes of equal total volume, the drum size from
//! the fill, a deterministic pour without overlaps, and the choice of wet particles.

use crate::model::drum::Drum;
use crate::model::laws;
use crate::model::mesh::Mesh;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Diameters of the classes: evenly spaced from `d_min` to `alpha d_min`
/// (for 3 classes: `d_min`, `(1+alpha)/2 d_min`, `alpha d_min`).
pub fn class_diameters(d_min: f64, alpha: f64, classes: u32) -> Vec<f64> {
    if classes == 1 {
        return vec![d_min];
    }
    (0..classes).map(|k| d_min * (1.0 + (alpha - 1.0) * k as f64 / (classes - 1) as f64)).collect()
}

/// Particle counts per class with equal total volume per class, summing to `count`
/// (largest-remainder rounding, deterministic).
pub fn class_counts(count: usize, diameters: &[f64]) -> Vec<usize> {
    let w: Vec<f64> = diameters.iter().map(|d| 1.0 / (d * d * d)).collect();
    let total: f64 = w.iter().sum();
    let exact: Vec<f64> = w.iter().map(|x| count as f64 * x / total).collect();
    let mut n: Vec<usize> = exact.iter().map(|x| x.floor() as usize).collect();
    let mut rest = count - n.iter().sum::<usize>();
    let mut order: Vec<usize> = (0..n.len()).collect();
    order.sort_by(|&a, &b| (exact[b] - exact[b].floor()).total_cmp(&(exact[a] - exact[a].floor())).then(a.cmp(&b)));
    for &k in order.iter().cycle() {
        if rest == 0 {
            break;
        }
        n[k] += 1;
        rest -= 1;
    }
    n
}

/// Solid volume (m^3) of the bed.
pub fn solid_volume(diameters: &[f64], counts: &[usize]) -> f64 {
    diameters.iter().zip(counts).map(|(d, &n)| n as f64 * laws::sphere_volume(0.5 * d)).sum()
}

/// docs/model.md 9 choice: bed volume = solid volume / 0.6.
pub const BED_SOLID_FRACTION: f64 = 0.6;

/// Drum diameter (m) for a fill: bed volume / drum volume = fill, with the drum's
/// length given or equal to the diameter. Uses the circle's area (the facets' area is
/// within 0.3 % of it at 48 facets).
pub fn diameter_for_fill(solid: f64, fill: f64, length: Option<f64>) -> f64 {
    match length {
        Some(l) => (4.0 * (solid / BED_SOLID_FRACTION / fill) / (std::f64::consts::PI * l)).sqrt(),
        None => diameter_for_fill_aspect(solid, fill, 1.0),
    }
}

/// The solid fraction of the pour's region past which a random pour cannot finish:
/// random sequential addition of equal spheres jams at 0.384 (Torquato et al. 2006), and
/// tries grow without bound on the way there; a polydisperse bed poured largest first jams
/// about as soon. bed.fill's largest, 0.5, is a solid fraction of 0.3 of the drum.
pub const POUR_LIMIT: f64 = 0.36;

/// Refuse at once a bed that no pour can fit into the drum (before `pour` spends its
/// tries on it): its solid volume as a share of the drum's, past what a random pour
/// reaches in bulk (a necessary condition: walls only lower it, so a bed that fits is never
/// refused), naming the fill it asks for, how many would fit and the diameter that holds it
/// at a 20 % fill at this length.
pub fn check_fits(drum: &Drum, diameters: &[f64], counts: &[usize]) -> Result<(), String> {
    let solid = solid_volume(diameters, counts);
    let share = solid / drum.volume();
    if share <= POUR_LIMIT {
        return Ok(());
    }
    let fill = share / BED_SOLID_FRACTION;
    let total: usize = counts.iter().sum();
    let fits = (total as f64 * POUR_LIMIT / share).floor();
    let larger = match &drum.mesh {
        Some(m) => format!(
            "the mesh {} scaled by {:.3} more (drum.mesh_scale) holds them at a 20 % fill",
            m.source,
            (fill / 0.2).cbrt()
        ),
        None => format!(
            "a drum of diameter {:.4e} m at this length holds them at a 20 % fill",
            diameter_for_fill(solid, 0.2, Some(drum.length))
        ),
    };
    Err(format!(
        "{total} particles (solid volume {solid:.3e} m^3) do not fit the drum (diameter {:.4e} m, length {:.4e} m): \
         they ask for a fill of {:.0} % (bed volume at solid fraction {BED_SOLID_FRACTION} over the drum's), \
         {:.0} % of the drum as solid, past the {:.0} % a random pour reaches; \
         about {fits:.0} fit, or {larger}",
        drum.diameter,
        drum.length,
        100.0 * fill,
        100.0 * share,
        100.0 * POUR_LIMIT
    ))
}

/// Drum diameter (m) for a fill with the drum's length `aspect` times its diameter:
/// `pi D^2/4 * aspect D = bed volume / fill`.
pub fn diameter_for_fill_aspect(solid: f64, fill: f64, aspect: f64) -> f64 {
    // The drum's volume first, as `diameter_for_fill` takes it (aspect 1 gives its bits).
    let drum_volume = solid / BED_SOLID_FRACTION / fill;
    (4.0 * drum_volume / (std::f64::consts::PI * aspect)).cbrt()
}

/// Pour `diameters x counts` into the drum at random, without overlaps (random
/// sequential addition, largest first), deterministic from `seed`. Returns positions
/// and radii in the order placed, or an error saying how many fitted.
pub fn pour(drum: &Drum, diameters: &[f64], counts: &[usize], seed: u64) -> Result<(Vec<DVec3>, Vec<f64>), String> {
    if let Some(m) = &drum.mesh {
        return pour_mesh(m, diameters, counts, seed);
    }
    let half = DVec3::new(0.5 * drum.diameter, 0.5 * drum.length, 0.5 * drum.diameter);
    random_sequential(half, diameters, counts, seed, "the drum", "lower bed.fill or bed.count", |rng, d| {
        let r = 0.5 * d;
        // Keep a small gap to the walls so that nothing starts in contact.
        let rho_max = drum.apothem - r * 1.05;
        let y_max = 0.5 * drum.length - r * 1.05;
        if rho_max <= 0.0 || y_max < 0.0 {
            return Err(format!("a particle of diameter {d:.3e} m does not fit in the drum"));
        }
        // Uniform in the disc of radius rho_max and in y.
        let (u, a, yy): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
        let rho = rho_max * u.sqrt();
        let ang = a * std::f64::consts::TAU;
        Ok(DVec3::new(rho * ang.cos(), (2.0 * yy - 1.0) * y_max, rho * ang.sin()))
    })
}

/// `pour` into a mesh: candidates uniform in its box (centred on the axis), kept when
/// inside it and 5 % of their radius clear of every triangle (at t = 0 the drum frame is
/// the lab's).
fn pour_mesh(m: &Mesh, diameters: &[f64], counts: &[usize], seed: u64) -> Result<(Vec<DVec3>, Vec<f64>), String> {
    let (y0, y1) = m.y_range;
    let half = DVec3::new(m.radius, y0.abs().max(y1.abs()), m.radius);
    let what = format!("the mesh {}", m.source);
    random_sequential(
        half,
        diameters,
        counts,
        seed,
        &what,
        "lower bed.count, or check that the mesh encloses the bed",
        |rng, d| {
            let clear = 0.525 * d;
            for _ in 0..100_000 {
                let (x, y, z): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
                let p = DVec3::new((2.0 * x - 1.0) * m.radius, y0 + (y1 - y0) * y, (2.0 * z - 1.0) * m.radius);
                if m.holds(p, clear) {
                    return Ok(p);
                }
            }
            Err(format!("no place for a particle of diameter {d:.3e} m inside the mesh {} in 100000 tries: does it enclose the bed?", m.source))
        },
    )
}

/// Radius (m) of the ball that holds `diameters x counts` at solid fraction `packing`.
pub fn ball_radius(diameters: &[f64], counts: &[usize], packing: f64) -> f64 {
    (solid_volume(diameters, counts) / packing * 3.0 / (4.0 * std::f64::consts::PI)).cbrt()
}

/// Place `diameters x counts` at random without overlaps in a ball about the origin
/// holding them at solid fraction `packing` (random sequential addition, largest first).
pub fn pour_ball(
    diameters: &[f64],
    counts: &[usize],
    packing: f64,
    seed: u64,
) -> Result<(Vec<DVec3>, Vec<f64>), String> {
    let big = ball_radius(diameters, counts, packing);
    let d_max = diameters.iter().cloned().fold(0.0, f64::max);
    let half = DVec3::splat(big + d_max);
    random_sequential(half, diameters, counts, seed, "the ball", "lower cluster.packing", |rng, d| {
        let rmax = (big - 0.5 * d).max(0.0);
        // Uniform in the ball: rejection from the cube.
        loop {
            let p = DVec3::new(rng.gen::<f64>(), rng.gen::<f64>(), rng.gen::<f64>()) * 2.0 - DVec3::ONE;
            if p.length_squared() <= 1.0 {
                return Ok(p * rmax);
            }
        }
    })
}

/// Random sequential addition inside the box `[-half, half]`: `sample` draws a
/// candidate centre for a diameter; candidates that overlap one already placed are
/// dropped. Returns positions and radii in spatial (cell) order.
fn random_sequential(
    half: DVec3,
    diameters: &[f64],
    counts: &[usize],
    seed: u64,
    what: &str,
    remedy: &str,
    mut sample: impl FnMut(&mut ChaCha8Rng, f64) -> Result<DVec3, String>,
) -> Result<(Vec<DVec3>, Vec<f64>), String> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut order: Vec<(f64, usize)> = diameters.iter().cloned().zip(counts.iter().cloned()).collect();
    order.sort_by(|a, b| b.0.total_cmp(&a.0));
    let d_max = order[0].0;
    let cell = d_max;
    let dims = ((2.0 * half / cell).ceil() + DVec3::ONE).as_uvec3();
    let (nx, ny, nz) = (dims.x as usize, dims.y as usize, dims.z as usize);
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); nx * ny * nz];
    let cell_of = |p: DVec3| -> (usize, usize, usize) {
        let c = ((p + half) / cell).floor();
        ((c.x as usize).min(nx - 1), (c.y as usize).min(ny - 1), (c.z as usize).min(nz - 1))
    };
    let mut pos: Vec<DVec3> = Vec::new();
    let mut rad: Vec<f64> = Vec::new();
    let total: usize = counts.iter().sum();
    for (d, n) in order {
        let r = 0.5 * d;
        let mut placed = 0;
        let mut tries = 0usize;
        while placed < n {
            tries += 1;
            if tries > 2000 * n + 100_000 {
                return Err(format!(
                    "could place only {} of {total} particles in {what} without overlap; {remedy}",
                    pos.len()
                ));
            }
            let p = sample(&mut rng, d)?;
            let (cx, cy, cz) = cell_of(p);

            let mut ok = true;
            'outer: for z in cz.saturating_sub(1)..(cz + 2).min(nz) {
                for y in cy.saturating_sub(1)..(cy + 2).min(ny) {
                    for x in cx.saturating_sub(1)..(cx + 2).min(nx) {
                        for &q in &grid[(z * ny + y) * nx + x] {
                            let q = q as usize;
                            let s = rad[q] + r;
                            if (pos[q] - p).length_squared() < s * s {
                                ok = false;
                                break 'outer;
                            }
                        }
                    }
                }
            }
            if ok {
                grid[(cz * ny + cy) * nx + cx].push(pos.len() as u32);
                pos.push(p);
                rad.push(r);
                placed += 1;
            }
        }
    }
    // Spatial order (cells of one largest diameter, z-y-x) so that neighbours in space are
    // neighbours in memory.
    let mut idx: Vec<usize> = (0..pos.len()).collect();
    idx.sort_by_key(|&i| {
        let (x, y, z) = cell_of(pos[i]);
        ((z * ny + y) * nx + x, i)
    });
    Ok((idx.iter().map(|&i| pos[i]).collect(), idx.iter().map(|&i| rad[i]).collect()))
}

/// The bonds at wetting (docs/model.md, "Bonds at wetting"): the engine's rule, used here
/// to choose the wet particles.
pub use crate::engine::cpu::wetting::wetting_bonds;

/// The largest gap (m) at which a pair could hold a bridge at wetting: the rupture
/// distance of a bridge of both ends' whole liquid.
pub fn max_reach(theta: f64, liquid_i: f64, liquid_j: f64) -> f64 {
    laws::rupture_distance(theta, liquid_i + liquid_j)
}

/// What `choose_wet` needs of the liquid: each particle's liquid if it were wet (m^3)
/// and the contact angle (rad).
pub struct Wetting<'a> {
    pub liquid: &'a [f64],
    pub theta: f64,
}

/// docs/model.md 9: the seed granule near the centre top of the bed, and `free_wet` others
/// chosen at random. The centre top is taken (choice) at the bed's mean x, y = 0, and the
/// height of the bed's surface there: the 90th percentile of the particle tops within
/// one largest diameter of that x (robust to particles in flight above the surface).
/// The seed (choice, docs/model.md) is the paper's probe made one agglomerate
/// (`grow_seed`): it grows from the particle nearest that point (or, where that growth
/// stalls in a loose surface, the next nearest), each time taking the nearest particle
/// within `max_reach` of a member, and members that the bonds of `wetting_bonds` would
/// leave apart from the first particle's component are dropped (and the growth goes on),
/// so the seed is one granule at wetting. The free wet particles are drawn from the
/// particles farther than `max_reach` from every seed particle, so the granule starts as
/// the seed alone (`N_g = granule`).
/// Returns (seed, free) as particle indices, both sorted, and the point.
pub fn choose_wet(
    pos: &[DVec3],
    radius: &[f64],
    granule: usize,
    free_wet: usize,
    seed: u64,
    wetting: &Wetting,
) -> (Vec<u32>, Vec<u32>, DVec3) {
    let n = pos.len();
    let xc = pos.iter().map(|p| p.x).sum::<f64>() / n as f64;
    let dmax = 2.0 * radius.iter().cloned().fold(0.0, f64::max);
    let mut tops: Vec<f64> =
        pos.iter().zip(radius).filter(|(p, _)| (p.x - xc).abs() < dmax).map(|(p, r)| p.z + r).collect();
    tops.sort_by(f64::total_cmp);
    let ztop = if tops.is_empty() {
        pos.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max)
    } else {
        tops[(tops.len() * 9) / 10]
    };

    let point = DVec3::new(xc, 0.0, ztop);
    let mut idx: Vec<u32> = (0..n as u32).collect();
    idx.sort_by(|&a, &b| {
        (pos[a as usize] - point)
            .length_squared()
            .total_cmp(&(pos[b as usize] - point).length_squared())
            .then(a.cmp(&b))
    });
    let (liquid, theta) = (wetting.liquid, wetting.theta);
    let within = |i: usize, j: usize| {
        (pos[j] - pos[i]).length() - radius[i] - radius[j] <= max_reach(theta, liquid[i], liquid[j])
    };
    let seed_set = grow_seed(&idx, granule, &within, |members| {
        let bonds = wetting_bonds(pos, radius, liquid, members, theta);
        let labels = crate::experiment::granule::label_components(n, &bonds);
        let root = labels[members[0] as usize];
        members.iter().copied().filter(|&m| m == members[0] || (root >= 0 && labels[m as usize] == root)).collect()
    });
    let near_seed = |j: usize| seed_set.iter().any(|&i| within(i as usize, j));
    let mut rest: Vec<u32> = idx.iter().copied().filter(|&j| !near_seed(j as usize)).collect();
    rest.sort_unstable();
    let free_wet = free_wet.min(rest.len());
    // Partial Fisher-Yates with the scene's seed (a stream distinct from the pour's).
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5745_5444_454d_0001);
    for k in 0..free_wet {
        let j = rng.gen_range(k..rest.len());
        rest.swap(k, j);
    }
    let mut free: Vec<u32> = rest[..free_wet].to_vec();
    free.sort_unstable();
    let mut seed_set = seed_set;
    seed_set.sort_unstable();
    (seed_set, free, point)
}

/// Grow a seed of `size` through `order` (nearest the point first): from the nearest
/// particle, each time the first candidate `within` reach of a member joins; when the
/// seed is full, `connected` returns the members that hold together with the first, and
/// the growth goes on without the others (they are not tried again). A growth that stalls
/// short of `size` (it started on a particle in flight above the surface, or on a loose
/// cluster) is left, its particles with it, and the next nearest particle starts again;
/// the largest growth is returned only when none reaches `size`.
fn grow_seed(
    order: &[u32],
    size: usize,
    within: &impl Fn(usize, usize) -> bool,
    connected: impl Fn(&[u32]) -> Vec<u32>,
) -> Vec<u32> {
    let mut used = vec![false; order.len()];
    let mut best: Vec<u32> = Vec::new();
    for start in 0..order.len() {
        if used[start] {
            continue;
        }
        let members = grow_from(order, start, size, within, &connected, &mut used);
        if members.len() >= size {
            return members;
        }
        if members.len() > best.len() {
            best = members;
        }
    }
    best
}

/// One growth of `grow_seed` from `order[start]`, marking what it takes in `used`.
fn grow_from(
    order: &[u32],
    start: usize,
    size: usize,
    within: &impl Fn(usize, usize) -> bool,
    connected: &impl Fn(&[u32]) -> Vec<u32>,
    used: &mut [bool],
) -> Vec<u32> {
    used[start] = true;
    let mut members = vec![order[start]];
    loop {
        while members.len() < size {
            let next =
                (0..order.len()).find(|&k| !used[k] && members.iter().any(|&m| within(m as usize, order[k] as usize)));
            match next {
                Some(k) => {
                    used[k] = true;
                    members.push(order[k]);
                }
                None => return members,
            }
        }
        let kept = connected(&members);
        if kept.len() == members.len() {
            return members;
        }
        members = kept;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_have_equal_volume_and_the_right_sizes() {
        let d = class_diameters(1e-5, 3.0, 3);
        assert_eq!(d, vec![1e-5, 2.0 * 1e-5, 3.0 * 1e-5]);
        let n = class_counts(5000, &d);
        assert_eq!(n.iter().sum::<usize>(), 5000);
        let v: Vec<f64> = d.iter().zip(&n).map(|(d, &n)| n as f64 * d * d * d).collect();
        // Rounding to whole particles: one particle of the largest class in ~150.
        for x in &v {
            assert!((x / v[0] - 1.0).abs() < 0.02, "{v:?}");
        }
    }

    #[test]
    fn drum_size_matches_model_md() {
        // docs/model.md 9: about 30 d_min at alpha = 1 (5000 particles, 20 % fill, L = D).
        let d = class_diameters(1e-5, 1.0, 1);
        let s = solid_volume(&d, &[5000]);
        let dd = diameter_for_fill(s, 0.2, None);
        assert!((dd / 1e-5 - 30.3).abs() < 0.5, "{dd}");
        let d = class_diameters(1e-5, 5.0, 3);
        let s = solid_volume(&d, &class_counts(5000, &d));
        let dd = diameter_for_fill(s, 0.2, None);
        assert!((dd / 1e-5 - 43.0).abs() < 1.5, "{}", dd / 1e-5);
    }

    /// A particle in flight above the surface is nearest the centre top: the seed's
    /// growth from it stalls, so the seed grows from the next nearest, in the bed, and
    /// holds together; free wet particles keep out of its reach.
    #[test]
    fn seed_growth_restarts_below_a_particle_in_flight() {
        let r = 5e-4;
        // A row of 12 touching spheres along x at z = 0, and one sphere 10 diameters above
        // its middle (the "top" the choice aims at is near it).
        let mut pos: Vec<DVec3> = (0..12).map(|k| DVec3::new(2.0 * r * (k as f64 - 5.5), 0.0, 0.0)).collect();
        pos.push(DVec3::new(0.0, 0.0, 20.0 * r));
        let radius = vec![r; pos.len()];
        let liquid: Vec<f64> = radius.iter().map(|&x| 0.09 * laws::sphere_volume(x)).collect();
        let wetting = Wetting { liquid: &liquid, theta: std::f64::consts::FRAC_PI_6 };
        let (seed, free, _) = choose_wet(&pos, &radius, 5, 3, 1, &wetting);
        assert_eq!(seed.len(), 5);
        assert!(!seed.contains(&12), "the particle in flight joined the seed: {seed:?}");
        let bonds = wetting_bonds(&pos, &radius, &liquid, &seed, wetting.theta);
        let labels = crate::experiment::granule::label_components(pos.len(), &bonds);
        assert!(seed.iter().all(|&i| labels[i as usize] == labels[seed[0] as usize] && labels[i as usize] >= 0));
        for &f in &free {
            assert!(seed.iter().all(|&s| (pos[f as usize] - pos[s as usize]).length() - 2.0 * r
                > max_reach(wetting.theta, liquid[0], liquid[0])));
        }
    }

    #[test]
    fn pour_has_no_overlap_and_is_deterministic() {
        let drum = Drum::new(4e-4, 4e-4, 48, 0.0);
        let d = class_diameters(1e-5, 3.0, 3);
        let n = class_counts(2000, &d);
        let (p1, r1) = pour(&drum, &d, &n, 7).unwrap();
        let (p2, _) = pour(&drum, &d, &n, 7).unwrap();
        assert_eq!(p1, p2);
        for i in 0..p1.len() {
            assert!(drum.contains(p1[i], 0.0));
            for j in 0..i {
                assert!((p1[i] - p1[j]).length() >= r1[i] + r1[j]);
            }
        }
    }
}
