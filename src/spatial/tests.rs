//! Tests of the cell grid, the pair search and the Verlet list.

use super::cells::*;
use super::verlet::*;
use crate::isa::Isa;
use glam::DVec3;

fn radius_of(n: usize) -> Vec<f64> {
    vec![0.1; n]
}

#[test]
fn staleness_uses_the_two_largest_relative_displacements() {
    let x: Vec<DVec3> = (0..10).map(|k| DVec3::new(k as f64, 0.0, 0.0)).collect();
    let list = VerletList::build(&x, &radius_of(10), 0.4, |_, _| false, Isa::detect());
    let moved = |shifts: &[(usize, DVec3)]| {
        let mut y: Vec<DVec3> = x.iter().map(|p| *p + DVec3::new(0.0, 5.0, 0.0)).collect();
        for &(k, d) in shifts {
            y[k] += d;
        }
        list.is_stale(&y)
    };
    // A rigid translation is free; one particle may use almost the whole skin, since its
    // partner can only have moved as much as the second largest displacement.
    assert!(!moved(&[]));
    assert!(!moved(&[(3, DVec3::new(0.39, 0.0, 0.0))]));
    assert!(!moved(&[(3, DVec3::X * 0.2), (4, -DVec3::X * 0.19)]));
    assert!(moved(&[(3, DVec3::X * 0.2), (4, -DVec3::X * 0.21)]));
}

#[test]
fn a_free_particle_uses_half_its_clearance() {
    // A row of particles at spacing 1, and one more particle 4.5 beyond its end.
    let mut x: Vec<DVec3> = (0..10).map(|k| DVec3::new(k as f64, 0.0, 0.0)).collect();
    x.push(DVec3::new(13.5, 0.0, 0.0));
    let radius = vec![0.4; 11];
    let (skin, lone) = (0.3, 10);
    let list = VerletList::build_with_clearance(
        &x,
        &radius,
        skin,
        |_, _| false,
        |p| p == lone,
        Isa::detect(),
    );
    // The row's end is 4.5 - 0.8 = 3.7 away, beyond the search's reach of 3 cells of 1.1:
    // the clearance is that reach, 3.3 - 0.8.
    let c = f64::from(list.clearance()[lone]);
    let reach = 3.0 * (2.0 * 0.4 + skin) - 0.8;
    assert!((c - reach).abs() < 1e-6, "clearance {c}, reach {reach}");
    assert_eq!(list.free_count(), 1);
    let stale = |moves: &[(usize, f64)]| {
        let mut d = Drift::default();
        for k in 0..11 {
            let dx = moves.iter().find(|m| m.0 == k).map_or(0.0, |m| m.1);
            d.add(DVec3::X * dx, DVec3::ZERO, list.clearance()[k]);
        }
        d.exceeds(skin)
    };
    // It may close half its clearance (8 skins here), towards the row or away from it, while
    // the row's particles share the skin; the ordinary rule ignores it.
    assert!(!stale(&[(lone, -0.49 * c)]));
    assert!(stale(&[(lone, -0.51 * c)]));
    assert!(!stale(&[(lone, 0.49 * c)]));
    assert!(!stale(&[(lone, -0.49 * c), (9, 0.14), (8, -0.14)]));
    assert!(stale(&[(lone, -0.3 * c), (9, 0.16), (8, -0.16)]));
}

#[test]
fn a_growth_reserve_leaves_motion_the_rest_of_the_skin() {
    // Two particles approaching by 0.15 each use 0.3 of a 0.4 skin: fresh without a reserve,
    // stale once 0.2 of the skin is kept for growth; a free particle's half clearance shrinks
    // by the reserve too.
    let x: Vec<DVec3> = (0..10).map(|k| DVec3::new(k as f64, 0.0, 0.0)).collect();
    let mut list = VerletList::build(&x, &radius_of(10), 0.4, |_, _| false, Isa::detect());
    let mut d = Drift::default();
    for k in 0..10 {
        let dx = [0.0, 0.15, -0.15][usize::from(k == 3) + 2 * usize::from(k == 4)];
        d.add(DVec3::X * dx, DVec3::ZERO, 0.0);
    }
    assert!(!list.observe(&d, 0.0));
    assert!(!list.observe(&d, 0.09));
    assert!(list.observe(&d, 0.11));
    let mut free = Drift::default();
    free.add(DVec3::X * 0.9, DVec3::ZERO, 2.0);
    assert!(!list.observe(&free, 0.19));
    assert!(list.observe(&free, 0.21));
}

/// The time-step loop's form: one drift per step against the previous step's box centre.
#[test]
fn observed_drift_lags_the_shift_by_one_step() {
    let x: Vec<DVec3> = (0..10).map(|k| DVec3::new(k as f64, 0.0, 0.0)).collect();
    let mut list = VerletList::build(&x, &radius_of(10), 0.4, |_, _| false, Isa::detect());
    let step = |y: &[DVec3], list: &mut VerletList| {
        let mut d = Drift::default();
        for (p, r) in y.iter().zip(list.reference()) {
            d.add(*p - *r, list.shift(), 0.0);
        }
        list.observe(&d, 0.0)
    };
    // The sample flies at 0.1 per step: each step's test sees 0.1 per particle against the
    // lagged shift (0.1 + 0.1 < 0.4), so flying for 50 steps never makes the list stale.
    let mut y = x.clone();
    for _ in 0..50 {
        y.iter_mut().for_each(|p| p.y += 0.1);
        assert!(!step(&y, &mut list));
    }
    assert!((list.shift().y - 5.0).abs() < 1e-12);
    // Two particles approaching by 0.45 on top of the flight: stale (their |d - u| are
    // |(0.25, 0.1)| + |(0.2, 0.1)| = 0.49 > 0.4 with the lag); by 0.2, not.
    y.iter_mut().for_each(|p| p.y += 0.1);
    let mut close = y.clone();
    close[3].x += 0.1;
    close[4].x -= 0.1;
    assert!(!step(&close, &mut list.clone()));
    y[3].x += 0.25;
    y[4].x -= 0.2;
    assert!(step(&y, &mut list));
}

/// A small deterministic generator for the randomized tests.
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn neighborhood_matches_brute_force() {
    let mut rnd = uniform(7);
    let n = 400;
    let pts: Vec<DVec3> = (0..n)
        .map(|_| DVec3::new(rnd(), rnd(), rnd()) * 40.0)
        .collect();
    let radius: Vec<f64> = (0..n).map(|_| 0.3 + 0.2 * rnd()).collect();
    let r_max = radius.iter().copied().fold(0.0, f64::max);
    let cell = 2.0 * r_max + 0.4;
    // The cloud as it is, in a sparse grid with a bitmap of its cells; with a far outlier,
    // in a sparse grid too large for one; and squeezed, in a dense grid.
    let (exact, bounded, listed) = check_neighborhoods(&pts, &radius, cell, "bitmap");
    assert!(
        exact > 100 && bounded > 100 && listed > 50,
        "{exact} {bounded} {listed}"
    );
    let mut far_out = pts.clone();
    far_out.push(DVec3::splat(1e5));
    let mut far_radius = radius.clone();
    far_radius.push(0.4);
    check_neighborhoods(&far_out, &far_radius, cell, "map");
    let squeezed: Vec<DVec3> = pts.iter().map(|&p| 0.3 * p).collect();
    let (_, _, listed) = check_neighborhoods(&squeezed, &radius, cell, "dense");
    assert!(listed > 50, "{listed}");
}

/// Every point's [`CellGrid::neighborhood`] against brute force, in a grid of the given
/// layout; returns how many clearances were exact, how many were the bound, and how many
/// points were listed in the bands.
fn check_neighborhoods(
    pts: &[DVec3],
    radius: &[f64],
    cell: f64,
    layout: &str,
) -> (usize, usize, usize) {
    let n = pts.len();
    let r_max = radius.iter().copied().fold(0.0, f64::max);
    let grid = CellGrid::new(pts, cell);
    let got_layout = match &grid.cells {
        Cells::Dense(_) => "dense",
        Cells::Sparse { bits, .. } if !bits.is_empty() => "bitmap",
        Cells::Sparse { .. } => "map",
    };
    assert_eq!(got_layout, layout);
    let (near, far) = (0.4, 2.5);
    let (mut exact, mut bounded, mut listed) = (0, 0, 0);
    for p in 0..n {
        // Every third point is "bonded" to p and must be ignored.
        let skip = |q: usize| (p + q).is_multiple_of(3);
        let Some(got) = grid.neighborhood(pts, radius, p, r_max, 3, (near, far), 1000, skip) else {
            panic!("point {p}: more than 1000 in the band");
        };
        let others = || (0..n).filter(|&q| q != p && !skip(q));
        let touch = |q: usize| radius[p] + radius[q];
        let dist = |q: usize| (pts[q] - pts[p]).length();
        let mut between: Vec<u32> = others()
            .filter(|&q| dist(q) >= touch(q) + near && dist(q) < touch(q) + far)
            .map(|q| q as u32)
            .collect();
        let mut got_between = got.between.clone();
        got_between.sort_unstable();
        between.sort_unstable();
        assert_eq!(got_between, between, "point {p}");
        listed += between.len();
        let want = others()
            .filter(|&q| dist(q) >= touch(q) + far)
            .map(|q| dist(q) - touch(q))
            .fold(f64::INFINITY, f64::min);
        let reach = 3.0 * cell - radius[p] - r_max;
        assert!(
            got.clearance <= want,
            "point {p}: {} above {want}",
            got.clearance
        );
        if want <= reach {
            assert_eq!(got.clearance, want, "point {p}: in range, so exact");
            exact += 1;
        } else {
            assert_eq!(
                got.clearance, reach,
                "point {p}: out of range, so the bound"
            );
            bounded += 1;
        }
    }
    (exact, bounded, listed)
}

/// Free particles on collision courses, with a jittering cluster and with each other: in
/// every step the list is not stale, no pair missing from it may touch; and the free rule
/// must save rebuilds.
#[test]
fn free_particles_never_miss_a_contact() {
    // (rebuilds, free particles seen at rebuilds, pairs checked, closest unlisted gap)
    let trial = |seed: u64, loose: bool| {
        let mut rnd = uniform(seed);
        let rnd_dir = |rnd: &mut dyn FnMut() -> f64| {
            DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize_or(DVec3::X)
        };
        let mut x = Vec::new();
        for a in 0..3 {
            for b in 0..3 {
                for c in 0..3 {
                    x.push(DVec3::new(a as f64, b as f64, c as f64));
                }
            }
        }
        let cluster = x.len();
        let mut v = vec![DVec3::ZERO; cluster];
        let centre = DVec3::ONE;
        // Two particles aimed at the cluster's centre from 4-9 away, and two aimed at each
        // other from 2-7 apart, all at 0.05-0.15 per step.
        for _ in 0..2 {
            let dir = rnd_dir(&mut rnd);
            x.push(centre + dir * (4.0 + 5.0 * rnd()));
            v.push(-dir * (0.05 + 0.1 * rnd()));
        }
        let (dir, mid) = (rnd_dir(&mut rnd), centre + rnd_dir(&mut rnd) * 12.0);
        let half = 1.0 + 2.5 * rnd();
        x.push(mid + dir * half);
        v.push(-dir * (0.05 + 0.1 * rnd()));
        x.push(mid - dir * half);
        v.push(dir * (0.05 + 0.1 * rnd()));
        let n = x.len();
        let radius: Vec<f64> = (0..n).map(|_| 0.4 + 0.07 * rnd()).collect();
        let skin = 0.3;
        let x0 = x.clone();
        // Cluster neighbors are "bonded": out of the list and out of the check.
        let exclude =
            |i: usize, j: usize| i < cluster && j < cluster && (x0[i] - x0[j]).length() < 1.5;
        let build = |x: &[DVec3]| {
            VerletList::build_with_clearance(
                x,
                &radius,
                skin,
                exclude,
                |p| loose && p >= cluster,
                Isa::detect(),
            )
        };
        let mut list = build(&x);
        let (mut rebuilds, mut free_seen, mut checked) = (0, list.free_count(), 0);
        let mut closest = f64::INFINITY;
        for _ in 0..90 {
            for k in 0..n {
                let jitter = if k < cluster { 0.02 } else { 0.0 };
                x[k] += v[k] + jitter * DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
            }
            let mut d = Drift::default();
            for ((p, r), c) in x.iter().zip(list.reference()).zip(list.clearance()) {
                d.add(*p - *r, list.shift(), *c);
            }
            if list.observe(&d, 0.0) {
                list = build(&x);
                rebuilds += 1;
                free_seen += list.free_count();
                continue;
            }
            let listed: std::collections::HashSet<(u32, u32)> = list
                .first
                .iter()
                .copied()
                .zip(list.second.iter().copied())
                .collect();
            for i in 0..n {
                for j in i + 1..n {
                    if !exclude(i, j) && !listed.contains(&(i as u32, j as u32)) {
                        let gap = (x[j] - x[i]).length() - radius[i] - radius[j];
                        closest = closest.min(gap);
                        checked += 1;
                    }
                }
            }
        }
        (rebuilds, free_seen, checked, closest)
    };
    let (mut ordinary, mut with_free, mut free_seen, mut checked) = (0, 0, 0, 0);
    let mut closest = f64::INFINITY;
    for seed in 0..300 {
        let (r, none_free, _, gap) = trial(seed, false);
        assert_eq!(none_free, 0);
        assert!(
            gap >= 0.0,
            "seed {seed}, ordinary: a missed contact, gap {gap}"
        );
        ordinary += r;
        let (r, seen, c, gap) = trial(seed, true);
        assert!(gap >= 0.0, "seed {seed}, free: a missed contact, gap {gap}");
        closest = closest.min(gap);
        (with_free, free_seen, checked) = (with_free + r, free_seen + seen, checked + c);
    }
    assert!(
        free_seen > 300 && checked > 1_000_000,
        "{free_seen} free, {checked} pairs"
    );
    // The free rule lets unlisted pairs come close: the test probes its edge.
    assert!(closest < 0.05, "closest unlisted gap {closest}");
    // Every trial's particles end near one another, where none is free; the free rule saves
    // rebuilds only on the way (it is measured alone in `a_free_particle_uses_half_its_clearance`).
    assert!(
        4 * with_free < 3 * ordinary,
        "rebuilds: {with_free} with free particles, {ordinary} without"
    );
}

#[test]
fn pairs_match_brute_force() {
    let mut pts = Vec::new();
    let mut s = 12345u64;
    let mut rnd = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..2000 {
        pts.push(DVec3::new(rnd(), rnd(), rnd()) * 10.0 - 5.0);
    }
    let cut = 0.7;
    let grid = CellGrid::new(&pts, cut);
    let got = grid.pairs(&pts, |_, _, d| d < cut);
    // The vector distance tests (where the CPU has AVX2) and the one-at-a-time ones find
    // the same pairs in the same order.
    assert_eq!(
        grid.pairs_with(&pts, |_, _, d| d < cut, Isa::portable()),
        got
    );
    // A far outlier makes the bounding box huge: the sparse layout must agree, with its
    // keys packed (1.4e4 cells across) or, past 2^21 cells (1.4e7), compared as tuples.
    assert!(matches!(grid.cells, Cells::Dense(_)));
    for far in [1e4, 1e7] {
        let mut sparse_pts = pts.clone();
        sparse_pts.push(DVec3::splat(far));
        let sparse = CellGrid::new(&sparse_pts, cut);
        assert!(matches!(sparse.cells, Cells::Sparse { .. }));
        assert_eq!(sparse.pairs(&sparse_pts, |_, _, d| d < cut), got);
    }
    let mut want = Vec::new();
    for i in 0..pts.len() {
        for j in i + 1..pts.len() {
            if (pts[j] - pts[i]).length() < cut {
                want.push((i as u32, j as u32));
            }
        }
    }
    assert_eq!(got, want);
}
