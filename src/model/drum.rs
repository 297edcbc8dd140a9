//! The faceted rotating drum of docs/model.md 8: `N_f` planar facets whose edges lie on the
//! circle of diameter `D` (the first edge at angle 0 from +x at t = 0), closed by end
//! planes at `y = +-L/2`, all turning about +y at `omega`.
//!
//! Angles are measured from +x towards -z, the sense in which a rotation about +y turns
//! the x-z plane, so the drum frame is the lab frame turned by `phase = omega t`.
//!
//! A drum from a mesh (`Drum::from_mesh`, docs/model.md 8b) replaces the facets and end
//! planes with the mesh's triangles, which turn the same way; `contacts` then finds them in
//! the drum frame.

use super::mesh::{Mesh, NearCache};
use glam::DVec3;
use std::f64::consts::PI;
use std::sync::Arc;

#[derive(Debug, Clone)]
pub struct Drum {
    /// m, diameter of the circle through the facet edges
    pub diameter: f64,
    /// m, distance between the end planes
    pub length: f64,
    pub facets: u32,
    /// rad/s about +y
    pub omega: f64,
    /// angular width of a facet (rad)
    pub facet_angle: f64,
    /// distance from the axis to a facet plane (m)
    pub apothem: f64,
    /// half the chord of a facet (m)
    pub half_chord: f64,
    /// angle at t = 0 (rad): a run restarted from a state continues the drum's turn
    pub phase0: f64,
    /// the walls from a mesh instead of the facets (then `facets` is 0)
    pub mesh: Option<Arc<Mesh>>,
}

/// A particle-wall contact, as the contact laws need it.
#[derive(Debug, Clone, Copy)]
pub struct WallContact {
    /// facet index, or `facets` (+y end) / `facets + 1` (-y end)
    pub wall: u32,
    /// unit normal from the particle centre towards the wall
    pub n: DVec3,
    /// gap (m), negative = overlap
    pub delta: f64,
}

impl Drum {
    pub fn new(diameter: f64, length: f64, facets: u32, omega: f64) -> Drum {
        let facet_angle = 2.0 * PI / facets as f64;
        Drum {
            diameter,
            length,
            facets,
            omega,
            facet_angle,
            apothem: 0.5 * diameter * (0.5 * facet_angle).cos(),
            half_chord: 0.5 * diameter * (0.5 * facet_angle).sin(),
            phase0: 0.0,
            mesh: None,
        }
    }

    /// A drum whose walls are `mesh`'s triangles, `diameter` and `length` its extent across
    /// and along the axis (for the Froude number and the fill).
    pub fn from_mesh(mesh: Arc<Mesh>, diameter: f64, length: f64, omega: f64) -> Drum {
        Drum {
            diameter,
            length,
            facets: 0,
            omega,
            facet_angle: 0.0,
            apothem: mesh.radius,
            half_chord: 0.0,
            phase0: 0.0,
            mesh: Some(mesh),
        }
    }

    /// `Omega = sqrt(2 g Fr / D)`, paper eq. (11).
    pub fn omega_from_froude(froude: f64, g: f64, diameter: f64) -> f64 {
        (2.0 * g * froude / diameter).sqrt()
    }

    /// Rotation period (s); infinite for a drum at rest.
    pub fn period(&self) -> f64 {
        2.0 * PI / self.omega.abs()
    }

    /// Angle the drum has turned through at time t, reduced to [0, 2 pi).
    pub fn phase(&self, t: f64) -> f64 {
        (self.phase0 + self.omega * t).rem_euclid(2.0 * PI)
    }

    /// Velocity of the drum's material point at `p` (m/s): `Omega x p`.
    #[inline(always)]
    pub fn wall_velocity(&self, p: DVec3) -> DVec3 {
        DVec3::new(self.omega * p.z, 0.0, -self.omega * p.x)
    }

    /// The bounds a particle centre leaves the drum past, (squared radius, half length):
    /// computed once for a loop over many centres (`beyond`).
    pub fn escape_limits(&self) -> (f64, f64) {
        if let Some(m) = &self.mesh {
            return (m.radius * m.radius, m.y_range.0.abs().max(m.y_range.1.abs()));
        }
        let rr = 0.5 * self.diameter;
        (rr * rr, 0.5 * self.length)
    }

    /// Whether a centre has left the drum (beyond the circle or an end plane) whose
    /// `escape_limits` are given.
    #[inline(always)]
    pub fn beyond(r: DVec3, (r2, h): (f64, f64)) -> bool {
        r.x * r.x + r.z * r.z > r2 || r.y.abs() > h
    }

    /// The facets' orientation at a phase, computed once per step for every contact test.
    pub fn pose(&self, phase: f64) -> DrumPose {
        let (s, c) = phase.sin_cos();
        DrumPose { phase, facets: (0..self.facets).map(|k| self.facet_frame(k, phase)).collect(), rot: (c, s) }
    }

    /// Whether a centre lies inside the facet prism (or the mesh) at the given phase (for
    /// validating explicit particles).
    pub fn contains(&self, r: DVec3, phase: f64) -> bool {
        if let Some(m) = &self.mesh {
            return m.inside(self.pose(phase).to_drum(r));
        }
        if r.y.abs() > 0.5 * self.length {
            return false;
        }
        (0..self.facets).all(|k| {
            let (o, _) = self.facet_frame(k, phase);
            r.x * o.x + r.z * o.z <= self.apothem
        })
    }

    /// Outward unit normal and tangent of facet k at the given phase.
    #[inline(always)]
    fn facet_frame(&self, k: u32, phase: f64) -> (DVec3, DVec3) {
        let a = (k as f64 + 0.5) * self.facet_angle + phase;
        let (s, c) = a.sin_cos();
        (DVec3::new(c, 0.0, -s), DVec3::new(-s, 0.0, -c))
    }

    /// The walls a sphere overlaps (gap < 0), written to `out`; returns how many.
    ///
    /// The gap to a facet is the distance from the centre to the nearest point of the
    /// facet (its plane inside its strip, else its nearer edge), so the gap and the
    /// elastic energy are continuous as a sphere rolls across an edge; inside the convex
    /// prism a centre is never past both ends of two neighbouring facets, so an edge is
    /// never counted twice.
    #[inline]
    pub fn contacts(&self, r: DVec3, radius: f64, pose: &DrumPose, out: &mut [WallContact; 4]) -> usize {
        if let Some(m) = &self.mesh {
            let n = m.contacts(pose.to_drum(r), radius, out);
            for c in &mut out[..n] {
                c.n = pose.to_lab(c.n);
            }
            return n;
        }
        // Far from the mantle: no facet can be touched (the cheap, common case).
        let mut count = 0;
        if self.near_mantle(r, radius) {
            count = self.facet_contacts(self.nearest_facet_of(r, pose), r, radius, pose, out);
        }
        let h = 0.5 * self.length;
        let dp = h - r.y - radius;
        if dp < 0.0 {
            out[count] = WallContact { wall: self.facets, n: DVec3::Y, delta: dp };
            count += 1;
        }
        let dm = h + r.y - radius;
        if dm < 0.0 {
            out[count] = WallContact { wall: self.facets + 1, n: -DVec3::Y, delta: dm };
            count += 1;
        }
        count
    }

    /// `contacts` through a particle's kept triangles (`mesh::NearCache`; the facets of the
    /// built-in drum keep none): the same contacts.
    #[inline]
    pub fn contacts_kept(
        &self,
        r: DVec3,
        radius: f64,
        pose: &DrumPose,
        kept: &mut NearCache,
        out: &mut [WallContact; 4],
    ) -> usize {
        let Some(m) = &self.mesh else { return self.contacts(r, radius, pose, out) };
        let n = m.contacts_near(pose.to_drum(r), radius, kept, out);
        for c in &mut out[..n] {
            c.n = pose.to_lab(c.n);
        }
        n
    }

    /// The facets `k0 - 1`, `k0`, `k0 + 1` that a sphere overlaps, in that order, written
    /// to `out`; returns how many.
    #[inline(always)]
    pub fn facet_contacts(&self, k0: i64, r: DVec3, radius: f64, pose: &DrumPose, out: &mut [WallContact; 4]) -> usize {
        let (nf, mut count) = (self.facets as i64, 0);
        for dk in [-1i64, 0, 1] {
            // `(k0 + dk).rem_euclid(nf)` for k0 in 0..nf, without its integer division
            // (tens of cycles, three times per sphere at the mantle).
            let k = match k0 + dk {
                k if k < 0 => k + nf,
                k if k >= nf => k - nf,
                k => k,
            } as u32;
            let (o, t) = pose.facets[k as usize];
            let (delta, n) = self.facet_gap(r, radius, o, t);
            if delta < 0.0 {
                out[count] = WallContact { wall: k, n, delta };
                count += 1;
            }
        }
        count
    }

    /// Whether a sphere can touch any wall: near the mantle or overlapping an end plane
    /// (the same tests as `contacts`, which finds none when this is false).
    #[inline(always)]
    pub fn may_touch(&self, r: DVec3, radius: f64, pose: &DrumPose) -> bool {
        if let Some(m) = &self.mesh {
            return !m.near(pose.to_drum(r)).is_empty();
        }
        let h = 0.5 * self.length;
        self.near_mantle(r, radius) || h - r.y - radius < 0.0 || h + r.y - radius < 0.0
    }

    /// Whether a sphere is close enough to the mantle to touch a facet (`near_mantle` in
    /// shaders/drum.wgsl).
    #[inline(always)]
    pub fn near_mantle(&self, r: DVec3, radius: f64) -> bool {
        let reach = self.apothem - radius;
        reach <= 0.0 || r.x * r.x + r.z * r.z >= reach * reach
    }

    /// The facet whose strip holds the centre's angle at `phase` (`nearest_facet` in
    /// shaders/drum.wgsl); it and its two neighbours are the facets a sphere can touch.
    /// The definition: the CPU engine takes `nearest_facet_of`, tested against this.
    #[inline(always)]
    pub fn nearest_facet(&self, r: DVec3, phase: f64) -> i64 {
        let psi = (-r.z).atan2(r.x);
        let rel = (psi - phase).rem_euclid(2.0 * PI);
        ((rel / self.facet_angle) as i64).min(self.facets as i64 - 1)
    }

    /// `nearest_facet` without `atan2` (3-4 % of a drum's step): a first guess from a
    /// cheap arctangent (within 0.004 rad), then a walk to the neighbour whose outward
    /// normal is nearer the centre's direction while there is one: a facet's strip is the
    /// set of angles nearest its normal (`r . o = |r| cos(psi - a_k)`). The same facet as
    /// `nearest_facet` except on a strip's edge to rounding, where either neighbour gives
    /// the same contacts in the same order to a sphere smaller than a facet's chord
    /// (`facet_contacts` tries both; the unit test below).
    #[inline(always)]
    pub fn nearest_facet_of(&self, r: DVec3, pose: &DrumPose) -> i64 {
        let (x, y) = (r.x, -r.z);
        let (ax, ay) = (x.abs(), y.abs());
        let t = ax.min(ay) / ax.max(ay).max(f64::MIN_POSITIVE);
        // atan(t) on [0, 1] to 0.0038 rad (pi/4 t + 0.273 t (1 - t)).
        let mut a = t * (0.25 * PI + 0.273 * (1.0 - t));
        if ay > ax {
            a = 0.5 * PI - a;
        }
        if x < 0.0 {
            a = PI - a;
        }
        if y < 0.0 {
            a = -a;
        }
        let mut rel = a - pose.phase;
        while rel < 0.0 {
            rel += 2.0 * PI;
        }
        let nf = self.facets as i64;
        let mut k = ((rel / self.facet_angle) as i64).min(nf - 1);
        let wrap = |k: i64| {
            if k < 0 {
                k + nf
            } else if k >= nf {
                k - nf
            } else {
                k
            }
        };
        let reach = |k: i64| {
            let (o, _) = pose.facets[k as usize];
            r.x * o.x + r.z * o.z
        };
        let mut d = reach(k);
        // Strictly nearer only, so that the walk ends (and stays put on an edge).
        loop {
            let (up, down) = (wrap(k + 1), wrap(k - 1));
            let (du, dd) = (reach(up), reach(down));
            if du > d {
                (k, d) = (up, du);
            } else if dd > d {
                (k, d) = (down, dd);
            } else {
                return k;
            }
        }
    }

    /// The gap from a sphere to the facet of outward normal `o` and tangent `t` and the
    /// unit vector from the centre towards it: the facet's plane inside its strip, else its
    /// nearer edge (`facet_gap` in shaders/drum.wgsl is its twin).
    #[inline(always)]
    pub fn facet_gap(&self, r: DVec3, radius: f64, o: DVec3, t: DVec3) -> (f64, DVec3) {
        let s = r.x * t.x + r.z * t.z;
        let depth = self.apothem - (r.x * o.x + r.z * o.z);
        let off = s - s.clamp(-self.half_chord, self.half_chord);
        if off == 0.0 {
            (depth - radius, o)
        } else {
            let dist = (depth * depth + off * off).sqrt();
            (dist - radius, (depth * o - off * t) / dist)
        }
    }

    /// Drum volume (m^3) of the faceted prism (or that the mesh encloses).
    pub fn volume(&self) -> f64 {
        if let Some(m) = &self.mesh {
            return m.volume;
        }
        0.5 * self.facets as f64 * self.diameter * self.diameter * 0.25 * self.facet_angle.sin() * self.length
    }
}

/// A drum's facet normals and tangents at one phase (see `Drum::pose`).
#[derive(Debug, Clone)]
pub struct DrumPose {
    pub phase: f64,
    facets: Vec<(DVec3, DVec3)>,
    /// (cos, sin) of the phase: the turn from the drum frame to the lab
    rot: (f64, f64),
}

impl DrumPose {
    /// A lab point in the drum frame (turned back by the phase about +y).
    #[inline(always)]
    pub fn to_drum(&self, r: DVec3) -> DVec3 {
        let (c, s) = self.rot;
        DVec3::new(r.x * c - r.z * s, r.y, r.x * s + r.z * c)
    }

    /// A drum-frame vector in the lab (turned by the phase about +y: angles grow from +x
    /// towards -z).
    #[inline(always)]
    pub fn to_lab(&self, v: DVec3) -> DVec3 {
        let (c, s) = self.rot;
        DVec3::new(v.x * c + v.z * s, v.y, -v.x * s + v.z * c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resting_sphere_touches_exactly_the_facet_below_it() {
        let d = Drum::new(1.0, 1.0, 48, 0.0);
        let mut out = [WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
        // Facet 11's midpoint is at (11.5 * 7.5) degrees from +x towards -z.
        let a = 11.5 * d.facet_angle;
        let r = DVec3::new(a.cos(), 0.0, -a.sin()) * (d.apothem - 0.009);
        assert_eq!(d.contacts(r, 0.01, &d.pose(0.0), &mut out), 1);
        assert_eq!(out[0].wall, 11);
        assert!((out[0].delta + 0.001).abs() < 1e-12);
        // The same point turned with the drum touches the same facet.
        let ph = 0.3;
        let rt = DVec3::new((a + ph).cos(), 0.0, -(a + ph).sin()) * (d.apothem - 0.009);
        assert_eq!(d.contacts(rt, 0.01, &d.pose(ph), &mut out), 1);
        assert_eq!(out[0].wall, 11);
    }

    #[test]
    fn near_a_vertex_both_facets_are_found() {
        let d = Drum::new(1.0, 1.0, 12, 0.0);
        let mut out = [WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
        // Just inside vertex 3, a sphere of radius 0.05 overlaps facets 2 and 3.
        let a = 3.0 * d.facet_angle;
        let r = DVec3::new(a.cos(), 0.0, -a.sin()) * 0.46;
        let n = d.contacts(r, 0.05, &d.pose(0.0), &mut out);
        let walls: Vec<u32> = out[..n].iter().map(|c| c.wall).collect();
        assert_eq!(walls, vec![2, 3]);
    }

    /// `nearest_facet_of` against `nearest_facet` (atan2) for centres at every angle and
    /// phase, 3 to 2000 facets: the same facet except where the centre's angle is within
    /// rounding of a strip's edge (`tie`: 2e-14 rad at 48 facets, 6e-13 at 2000), where
    /// either is the strip's. And the
    /// contacts from either facet are the same, in the same order, for spheres smaller than
    /// a chord near the mantle, centres on the edges included.
    #[test]
    fn the_facet_without_atan2_is_the_strip_of_atan2() {
        let mut g = 0x9E3779B97F4A7C15u64;
        let mut u = move || {
            g ^= g << 13;
            g ^= g >> 7;
            g ^= g << 17;
            (g >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut edges, mut walls, mut differ) = (0, 0, 0);
        for facets in [3, 12, 48, 64, 360, 2000] {
            let d = Drum::new(1.0, 1.0, facets, 0.0);
            for case in 0..20_000 {
                let phase = 2.0 * PI * u();
                let pose = d.pose(phase);
                // Every fifth centre exactly on an edge's angle.
                let psi =
                    if case % 5 == 0 { phase + (u() * facets as f64).floor() * d.facet_angle } else { 2.0 * PI * u() };
                let radius = 0.4 * d.half_chord * u();
                let rho = d.apothem - radius * 2.0 * u();
                let r = DVec3::new(rho * psi.cos(), 0.0, -rho * psi.sin());
                let (fast, exact) = (d.nearest_facet_of(r, &pose), d.nearest_facet(r, phase));
                // Where the two may differ: within the rounding of either test of the edge,
                // atan2 and the strip's arithmetic (a few eps of 2 pi) or the comparison of
                // two facets' r . o, whose difference there is |r| sin(a/2) times the angle
                // off the edge against a rounding of a few eps of |r|.
                let tie = 4.0 * f64::EPSILON * (2.0 * PI + 1.0 / (0.5 * d.facet_angle).sin());
                let rel = ((-r.z).atan2(r.x) - phase).rem_euclid(2.0 * PI) / d.facet_angle;
                let on_edge = (rel - rel.round()).abs() * d.facet_angle < tie;
                edges += on_edge as u32;
                differ += (fast != exact) as u32;
                assert!(
                    fast == exact || on_edge,
                    "{facets} facets, centre {r:?} phase {phase}: {fast} against {exact}"
                );
                let mut a = [WallContact { wall: 0, n: DVec3::ZERO, delta: 0.0 }; 4];
                let mut b = a;
                let (na, nb) = (
                    d.facet_contacts(fast, r, radius, &pose, &mut a),
                    d.facet_contacts(exact, r, radius, &pose, &mut b),
                );
                assert_eq!(na, nb, "{facets} facets, centre {r:?}");
                for (p, q) in a[..na].iter().zip(&b[..nb]) {
                    assert!(p.wall == q.wall && p.n == q.n && p.delta.to_bits() == q.delta.to_bits());
                }
                walls += na;
            }
        }
        // Where the two differ (on edges), the contacts' equality above is what holds.
        println!("{edges} centres on an edge, {differ} with the other facet, {walls} walls");
        assert!(edges > 10_000 && differ > 100 && walls > 50_000, "{edges} on an edge, {differ} differ, {walls} walls");
    }

    #[test]
    fn wall_velocity_turns_about_plus_y() {
        let d = Drum::new(1.0, 1.0, 48, 2.0);
        // A point at +x moves towards -z under a rotation about +y.
        assert_eq!(d.wall_velocity(DVec3::X), DVec3::new(0.0, 0.0, -2.0));
    }
}
