//! Convex polyhedra for the multiphase grains (paper Appendix A): hull, volume, centroid,
//! containment, clipping by a plane and intersection.
//!
//! A polyhedron is its vertex set and the outward face planes n . x <= c of its hull
//! (computed by parry3d's convex hull). Clipping by a half-space keeps the vertices inside
//! and adds the crossing point of every segment from an inside to an outside vertex; all of
//! those lie in the clipped body (it is convex), and the true new vertices, the crossings of
//! the hull's edges, are among them, so the hull of that set is the clipped polyhedron. The
//! intersection of two polyhedra is one clipped successively by the other's face planes.
//! Overlap tests in the packing loop use parry's GJK (`intersection_test`).

use glam::{DQuat, DVec3};
use parry3d_f64::shape::ConvexPolyhedron;
use parry3d_f64::transformation::try_convex_hull;

/// Below this volume (relative to the smaller body) two polyhedra count as touching, not
/// overlapping.
pub const OVERLAP_TOLERANCE: f64 = 1e-9;

/// A convex polyhedron.
#[derive(Debug, Clone)]
pub struct Polyhedron {
    /// Hull vertices.
    pub vertices: Vec<DVec3>,
    /// Outward unit normals and offsets of the hull's triangles: n . x <= c inside.
    pub planes: Vec<(DVec3, f64)>,
    /// Hull triangles (indices into `vertices`), outward.
    pub triangles: Vec<[u32; 3]>,
    volume: f64,
    centroid: DVec3,
}

impl Polyhedron {
    /// The convex hull of `points`; `None` when they span no volume.
    pub fn hull(points: &[DVec3]) -> Option<Self> {
        if points.len() < 4 {
            return None;
        }
        let (vertices, triangles) = try_convex_hull(points).ok()?;
        if vertices.len() < 4 || triangles.len() < 4 {
            return None;
        }
        let inner = vertices.iter().copied().sum::<DVec3>() / vertices.len() as f64;
        let mut volume = 0.0;
        let mut moment = DVec3::ZERO;
        let mut planes = Vec::with_capacity(triangles.len());
        let mut tris = Vec::with_capacity(triangles.len());
        for t in &triangles {
            let [a, b, c] = t.map(|k| vertices[k as usize]);
            let mut n = (b - a).cross(c - a);
            let mut tri = *t;
            if n.dot(a - inner) < 0.0 {
                n = -n;
                tri.swap(1, 2);
            }
            let area2 = n.length();
            if area2 == 0.0 {
                continue;
            }
            let n = n / area2;
            planes.push((n, n.dot(a)));
            tris.push(tri);
            let v = (a - inner).dot((b - inner).cross(c - inner)).abs() / 6.0;
            volume += v;
            moment += v * (inner + a + b + c) / 4.0;
        }
        if volume.is_nan() || volume <= 0.0 {
            return None;
        }
        Some(Self {
            vertices,
            planes,
            triangles: tris,
            volume,
            centroid: moment / volume,
        })
    }

    /// Volume.
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// Centroid of the solid.
    pub fn centroid(&self) -> DVec3 {
        self.centroid
    }

    /// Largest distance between two vertices: the max caliper diameter, the paper's grain size.
    pub fn max_caliper(&self) -> f64 {
        let v = &self.vertices;
        let mut best = 0.0f64;
        for i in 0..v.len() {
            for j in i + 1..v.len() {
                best = best.max((v[j] - v[i]).length_squared());
            }
        }
        best.sqrt()
    }

    /// Largest distance from the centroid to a vertex.
    pub fn bounding_radius(&self) -> f64 {
        self.vertices
            .iter()
            .map(|v| (*v - self.centroid).length())
            .fold(0.0, f64::max)
    }

    /// True when `p` lies inside, at least `margin` from every face.
    pub fn contains(&self, p: DVec3, margin: f64) -> bool {
        self.planes.iter().all(|(n, c)| n.dot(p) <= c - margin)
    }

    /// The polyhedron turned by `rotation` about its centroid, scaled by `scale` about it, and
    /// moved so its centroid is `centre`.
    pub fn placed(&self, rotation: DQuat, scale: f64, centre: DVec3) -> Self {
        let c = self.centroid;
        let points: Vec<DVec3> = self
            .vertices
            .iter()
            .map(|v| centre + scale * (rotation * (*v - c)))
            .collect();
        Self::hull(&points).expect("a rigid motion and a positive scale keep the volume")
    }

    /// The part with n . x <= c; `None` when nothing with volume is left.
    pub fn clip(&self, n: DVec3, c: f64) -> Option<Self> {
        let side: Vec<f64> = self.vertices.iter().map(|v| n.dot(*v) - c).collect();
        if side.iter().all(|s| *s <= 0.0) {
            return Some(self.clone());
        }
        let mut points: Vec<DVec3> = self
            .vertices
            .iter()
            .zip(&side)
            .filter(|(_, s)| **s <= 0.0)
            .map(|(v, _)| *v)
            .collect();
        if points.is_empty() {
            return None;
        }
        for (a, sa) in self.vertices.iter().zip(&side) {
            if *sa > 0.0 {
                continue;
            }
            for (b, sb) in self.vertices.iter().zip(&side) {
                if *sb > 0.0 {
                    let t = sa / (sa - sb);
                    points.push(*a + t * (*b - *a));
                }
            }
        }
        Self::hull(&points)
    }

    /// The intersection with `other`; `None` when it has no volume.
    pub fn intersection(&self, other: &Polyhedron) -> Option<Self> {
        let mut body = self.clone();
        for (n, c) in &other.planes {
            body = body.clip(*n, *c)?;
        }
        Some(body)
    }

    /// parry's shape of this polyhedron (world coordinates), for GJK overlap tests.
    pub fn shape(&self) -> Option<ConvexPolyhedron> {
        ConvexPolyhedron::from_convex_hull(&self.vertices)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(h: f64, c: DVec3) -> Polyhedron {
        let mut p = Vec::new();
        for i in [-1.0, 1.0] {
            for j in [-1.0, 1.0] {
                for k in [-1.0, 1.0] {
                    p.push(c + h * DVec3::new(i, j, k));
                }
            }
        }
        Polyhedron::hull(&p).unwrap()
    }

    #[test]
    fn cube_volume_centroid_caliper() {
        let c = cube(0.5, DVec3::new(1.0, 2.0, 3.0));
        assert!((c.volume() - 1.0).abs() < 1e-12);
        assert!((c.centroid() - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-12);
        assert!((c.max_caliper() - 3f64.sqrt()).abs() < 1e-12);
        assert!(c.contains(DVec3::new(1.0, 2.0, 3.4), 0.05));
        assert!(!c.contains(DVec3::new(1.0, 2.0, 3.46), 0.05));
    }

    #[test]
    fn clipping_a_cube_by_a_diagonal_plane_halves_it() {
        let c = cube(0.5, DVec3::ZERO);
        let n = DVec3::new(1.0, 1.0, 1.0).normalize();
        let half = c.clip(n, 0.0).unwrap();
        assert!((half.volume() - 0.5).abs() < 1e-12);
        // A corner cut x + y + z <= -1.5 + eps has volume (eps sqrt3)^3/6 ~ 0 -> tiny piece.
        let slab = c.clip(DVec3::X, 0.25).unwrap();
        assert!((slab.volume() - 0.75).abs() < 1e-12);
        assert!(c.clip(DVec3::X, -0.6).is_none());
    }

    #[test]
    fn intersection_of_offset_cubes_is_their_overlap_box() {
        let a = cube(0.5, DVec3::ZERO);
        let b = cube(0.5, DVec3::new(0.6, 0.3, 0.0));
        let i = a.intersection(&b).unwrap();
        // Overlap box: 0.4 x 0.7 x 1.0.
        assert!((i.volume() - 0.28).abs() < 1e-12, "{}", i.volume());
        assert!((i.centroid() - DVec3::new(0.3, 0.15, 0.0)).length() < 1e-12);
        let far = cube(0.5, DVec3::new(1.5, 0.0, 0.0));
        assert!(a.intersection(&far).is_none_or(|v| v.volume() < 1e-12));
    }
}
