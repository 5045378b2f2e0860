//! The grain packing of a multiphase sample, the paper's Appendix A.
//!
//! 1. A pool of `grains.pool_size` shapes: the hull of `grains.shape_vertices` random points
//!    on the unit sphere, stretched by up to `grains.shape_stretch` along random axes (each an
//!    individually evolved instance of a round reference shape), scaled to unit max caliper.
//! 2. `grains.count` (scaled to the sample volume) sizes (max caliper diameters) from the GEV distribution
//!    (`grains.gev_*`, sizes normalised by their mean), scaled together so the grains fill
//!    `grains.initial_fraction` of the confining sphere; each grain a random pool shape in a
//!    random orientation, placed at random inside the sphere without overlap, largest first.
//! 3. Monte-Carlo packing: `grains.moves_per_grain` moves per grain, each on a random grain: a
//!    random translation of length in [0, ds R], a rotation about each axis by an angle in
//!    [-dtheta, dtheta] (the paper's [0, dtheta] magnitude, either sense), and with probability
//!    P a translation towards the centre of length in [0, dr R]; accepted only when the grain
//!    stays inside the sphere and overlaps none.
//! 4. Expand-and-clip: every grain scaled by `grains.scale_factor` about its centroid; then
//!    every overlapping pair, in index order, clipped by the plane normal to the line joining
//!    their centroids through the centroid of their intersection. One pass leaves no overlap:
//!    each clip separates its pair, and later clips only remove material.

use glam::{DQuat, DVec3};
use parry3d_f64::math::Pose;
use parry3d_f64::query::intersection_test;
use parry3d_f64::shape::ConvexPolyhedron;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::gev::Gev;
use super::polyhedron::{OVERLAP_TOLERANCE, Polyhedron};
use super::sphere_volume;
use crate::params::GrainParams;
use crate::{Error, Result};

/// The packed, clipped grains and the record of how they got there.
#[derive(Debug, Clone)]
pub struct GrainPacking {
    /// Final grains (after expand-and-clip).
    pub grains: Vec<Polyhedron>,
    /// Max caliper diameters as placed, m.
    pub initial_sizes: Vec<f64>,
    /// Max caliper diameters after expand-and-clip, m.
    pub final_sizes: Vec<f64>,
    /// Grain volume over the sphere's volume as placed.
    pub initial_fraction: f64,
    /// Monte-Carlo moves accepted / attempted.
    pub moves_accepted: usize,
    /// Monte-Carlo moves attempted.
    pub moves_attempted: usize,
    /// Pairs clipped.
    pub clipped_pairs: usize,
}

/// A uniformly random rotation.
pub fn random_rotation(rng: &mut Xoshiro256PlusPlus) -> DQuat {
    let v = DVec3::new(
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
        StandardNormal.sample(rng),
    );
    let w: f64 = StandardNormal.sample(rng);
    let q = DQuat::from_xyzw(v.x, v.y, v.z, w);
    let l = q.length();
    if l > 1e-12 { q / l } else { DQuat::IDENTITY }
}

/// A uniformly random point of the unit ball (rejection from the cube).
fn random_in_ball(rng: &mut Xoshiro256PlusPlus) -> DVec3 {
    loop {
        let p = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if p.length_squared() <= 1.0 {
            return p;
        }
    }
}

fn random_unit(rng: &mut Xoshiro256PlusPlus) -> DVec3 {
    loop {
        let v = DVec3::new(
            StandardNormal.sample(rng),
            StandardNormal.sample(rng),
            StandardNormal.sample(rng),
        );
        let l = v.length();
        if l > 1e-9 {
            return v / l;
        }
    }
}

/// The shape pool, each of unit max caliper, centroid at the origin.
fn shape_pool(g: &GrainParams, rng: &mut Xoshiro256PlusPlus) -> Vec<Polyhedron> {
    (0..g.pool_size)
        .map(|_| {
            loop {
                let frame = random_rotation(rng);
                let stretch = DVec3::new(
                    1.0 + g.shape_stretch * rng.random_range(-1.0..=1.0),
                    1.0 + g.shape_stretch * rng.random_range(-1.0..=1.0),
                    1.0 + g.shape_stretch * rng.random_range(-1.0..=1.0),
                );
                let pts: Vec<DVec3> = (0..g.shape_vertices)
                    .map(|_| frame * (stretch * (frame.inverse() * random_unit(rng))))
                    .collect();
                if let Some(p) = Polyhedron::hull(&pts) {
                    let s = 1.0 / p.max_caliper();
                    break p.placed(DQuat::IDENTITY, s, DVec3::ZERO);
                }
            }
        })
        .collect()
}

/// A grain being packed: its pool shape, size and pose, and the body they make.
struct Grain {
    shape: usize,
    size: f64,
    rotation: DQuat,
    centre: DVec3,
    body: Polyhedron,
    hull: ConvexPolyhedron,
    reach: f64,
}

impl Grain {
    fn new(
        pool: &[Polyhedron],
        shape: usize,
        size: f64,
        rotation: DQuat,
        centre: DVec3,
    ) -> Option<Self> {
        let body = pool[shape].placed(rotation, size, centre);
        let hull = body.shape()?;
        let reach = body.bounding_radius();
        Some(Self {
            shape,
            size,
            rotation,
            centre,
            body,
            hull,
            reach,
        })
    }

    fn inside(&self, radius: f64) -> bool {
        self.centre.length() + self.reach <= radius
            || self.body.vertices.iter().all(|v| v.length() <= radius)
    }

    fn overlaps(&self, other: &Grain) -> bool {
        if (self.centre - other.centre).length() > self.reach + other.reach {
            return false;
        }
        intersection_test(&Pose::IDENTITY, &self.hull, &Pose::IDENTITY, &other.hull)
            .map(|r| r.intersecting)
            .unwrap_or(true)
    }
}

/// Packs `count` grains into a sphere of `radius` (m) per Appendix A.
pub fn pack_grains(
    radius: f64,
    count: usize,
    g: &GrainParams,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<GrainPacking> {
    let pool = shape_pool(g, rng);
    let gev = Gev {
        location: g.gev_location,
        scale: g.gev_scale,
        shape: g.gev_shape,
    };
    let mut sizes: Vec<f64> = Vec::with_capacity(count);
    while sizes.len() < count {
        let s = gev.quantile(rng.random_range(1e-12..1.0));
        // Sizes are positive and not absurdly spread: keep (0.1, 5) x the location.
        if s > 0.1 * g.gev_location && s < 5.0 * g.gev_location {
            sizes.push(s);
        }
    }
    let shapes: Vec<usize> = (0..count)
        .map(|_| rng.random_range(0..g.pool_size))
        .collect();
    let sphere = sphere_volume(radius);
    let unit_volume: f64 = sizes
        .iter()
        .zip(&shapes)
        .map(|(s, k)| s.powi(3) * pool[*k].volume())
        .sum();
    let lambda = (g.initial_fraction * sphere / unit_volume).cbrt();
    for s in &mut sizes {
        *s *= lambda;
    }
    // Largest first, so the random placement finds room.
    let mut order: Vec<usize> = (0..count).collect();
    order.sort_by(|a, b| sizes[*b].total_cmp(&sizes[*a]).then(a.cmp(b)));
    let mut grains: Vec<Grain> = Vec::with_capacity(count);
    const ATTEMPTS: usize = 20_000;
    for &k in &order {
        let mut placed = None;
        for _ in 0..ATTEMPTS {
            let centre = random_in_ball(rng) * radius;
            let rot = random_rotation(rng);
            let Some(cand) = Grain::new(&pool, shapes[k], sizes[k], rot, centre) else {
                continue;
            };
            if cand.inside(radius) && grains.iter().all(|o| !cand.overlaps(o)) {
                placed = Some(cand);
                break;
            }
        }
        match placed {
            Some(c) => grains.push(c),
            None => {
                return Err(Error::InvalidInput(format!(
                    "could not place grain {} of {} without overlap after {ATTEMPTS} tries; lower \
                     grains.initial_fraction ({}) or grains.count",
                    grains.len() + 1,
                    count,
                    g.initial_fraction
                )));
            }
        }
    }
    let initial_sizes: Vec<f64> = grains.iter().map(|gr| gr.body.max_caliper()).collect();
    let initial_fraction = grains.iter().map(|gr| gr.body.volume()).sum::<f64>() / sphere;

    // Monte-Carlo packing.
    let attempted = g.moves_per_grain * count;
    let mut accepted = 0;
    for _ in 0..attempted {
        let k = rng.random_range(0..grains.len());
        let gr = &grains[k];
        let mut centre = gr.centre + random_unit(rng) * rng.random_range(0.0..=g.ds * radius);
        let turn = DQuat::from_rotation_x(rng.random_range(-g.dtheta..=g.dtheta))
            * DQuat::from_rotation_y(rng.random_range(-g.dtheta..=g.dtheta))
            * DQuat::from_rotation_z(rng.random_range(-g.dtheta..=g.dtheta));
        if rng.random_bool(g.radial_probability) {
            let l = centre.length();
            if l > 0.0 {
                centre -= centre / l * rng.random_range(0.0..=g.dr * radius).min(l);
            }
        }
        let Some(cand) = Grain::new(
            &pool,
            gr.shape,
            gr.size,
            (turn * gr.rotation).normalize(),
            centre,
        ) else {
            continue;
        };
        if cand.inside(radius)
            && grains
                .iter()
                .enumerate()
                .all(|(j, o)| j == k || !cand.overlaps(o))
        {
            grains[k] = cand;
            accepted += 1;
        }
    }

    // Expand and clip.
    let mut bodies: Vec<Polyhedron> = grains
        .iter()
        .map(|gr| {
            gr.body
                .placed(DQuat::IDENTITY, g.scale_factor, gr.body.centroid())
        })
        .collect();
    let mut clipped = 0;
    for i in 0..bodies.len() {
        for j in i + 1..bodies.len() {
            let (a, b) = (&bodies[i], &bodies[j]);
            if (a.centroid() - b.centroid()).length() > a.bounding_radius() + b.bounding_radius() {
                continue;
            }
            let Some(common) = a.intersection(b) else {
                continue;
            };
            if common.volume() <= OVERLAP_TOLERANCE * a.volume().min(b.volume()) {
                continue;
            }
            let n = (b.centroid() - a.centroid()).normalize();
            let c = n.dot(common.centroid());
            let (na, nb) = (a.clip(n, c), b.clip(-n, -c));
            match (na, nb) {
                (Some(na), Some(nb)) => {
                    bodies[i] = na;
                    bodies[j] = nb;
                    clipped += 1;
                }
                _ => {
                    return Err(Error::InvalidInput(format!(
                        "expand-and-clip removed grain {i} or {j} entirely; lower \
                         grains.scale_factor ({})",
                        g.scale_factor
                    )));
                }
            }
        }
    }
    let final_sizes = bodies.iter().map(Polyhedron::max_caliper).collect();
    Ok(GrainPacking {
        grains: bodies,
        initial_sizes,
        final_sizes,
        initial_fraction,
        moves_accepted: accepted,
        moves_attempted: attempted,
        clipped_pairs: clipped,
    })
}

/// Fraction of the sphere of `radius` inside some grain, by `samples` Monte-Carlo points.
pub fn grain_volume_fraction(
    grains: &[Polyhedron],
    radius: f64,
    samples: usize,
    rng: &mut Xoshiro256PlusPlus,
) -> f64 {
    let reach: Vec<(DVec3, f64)> = grains
        .iter()
        .map(|g| (g.centroid(), g.bounding_radius()))
        .collect();
    let mut hit = 0usize;
    for _ in 0..samples {
        let p = random_in_ball(rng) * radius;
        if grains
            .iter()
            .zip(&reach)
            .any(|(g, (c, r))| (p - *c).length() <= *r && g.contains(p, 0.0))
        {
            hit += 1;
        }
    }
    hit as f64 / samples as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn packed_and_clipped_grains_do_not_overlap() {
        let g = GrainParams {
            count: 30,
            moves_per_grain: 50,
            ..GrainParams::default()
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let r = 5e-3;
        let p = pack_grains(r, 30, &g, &mut rng).unwrap();
        assert_eq!(p.grains.len(), 30);
        assert!(
            (p.initial_fraction - g.initial_fraction).abs() < 1e-9,
            "{}",
            p.initial_fraction
        );
        assert!(p.moves_accepted > 0 && p.clipped_pairs > 0);
        for i in 0..p.grains.len() {
            for j in i + 1..p.grains.len() {
                let (a, b) = (&p.grains[i], &p.grains[j]);
                if let Some(common) = a.intersection(b) {
                    let rel = common.volume() / a.volume().min(b.volume());
                    assert!(rel < 1e-6, "grains {i} and {j} overlap by {rel}");
                }
            }
        }
        let f = grain_volume_fraction(&p.grains, r, 20_000, &mut rng);
        assert!(f > p.initial_fraction, "expansion raised the fraction: {f}");
    }
}
