//! The periodic block: n1 x n2 x n3 cells of the lattice, each bond with its own drawn
//! thresholds, pulled quasi-statically along one axis until it separates.
//!
//! The block is linear elastic between breaks: the lattice sum's frame elements
//! ([`super::sum`]) on every intact bond, periodic in all three directions, so a bond from site
//! s to the image of site t moves its ends by u_s and eps r0 + u_t. The unknowns are every
//! site's displacement (over a) and rotation, and the five macroscopic strains other than the
//! pulled one, whose stresses stay zero (uniaxial stress). For a unit pulled strain the
//! equilibrium is solved by conjugate gradients (Jacobi preconditioned, matrix-free).
//!
//! Each intact bond's axial strain s_b and rule angle t_b are then linear in the load lambda: the
//! engine's own measures (`beam_bond`, [`BreakingAngle::angle`](crate::params::BreakingAngle))
//! at a tiny multiple of the solution, divided by it. The bond breaks at the smallest lambda that
//! meets the elliptic rule ([`breaking_rule`](crate::dem::laws::beam::breaking_rule)) with its
//! thresholds. The quasi-static test breaks the bond with the smallest such lambda, solves
//! again, and repeats; the stress at each break is lambda times the unit-strain stress, and the
//! tensile strength is the largest of them. The test ends when the stress at a break has fallen
//! below half that peak, or when the block carries no load.

use glam::{DQuat, DVec3};
use nalgebra::{SMatrix, SVector};

use super::cell::{bonds, geometry};
use super::sum::{element, frame};
use super::{Lattice, strain_tensor};
use crate::dem::laws::beam::{BeamGeometry, BreakMode, beam_bond, breaking_rule};
use crate::dem::laws::thresholds::ThresholdLaw;
use crate::{Error, Result};

type Element = SMatrix<f64, 12, 12>;

/// One bond of the block.
#[derive(Debug, Clone)]
struct BlockBond {
    /// Its two sites.
    s: usize,
    t: usize,
    /// Rest chord, m.
    rest: DVec3,
    /// The element in world axes, displacements over a.
    k: Element,
    /// The displacement of end j (over a) per unit Voigt strain.
    strain_map: SMatrix<f64, 3, 6>,
}

/// What a quasi-static tension test of the block gives.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockTest {
    /// Young's modulus of the intact block along the pulled axis, Pa.
    pub young: f64,
    /// The tensile strength: the largest stress at a break, Pa.
    pub strength: f64,
    /// The pulled strain at that break.
    pub strain_at_peak: f64,
    /// Bonds broken up to and including that break.
    pub broken_at_peak: usize,
    /// Of those, the breaks the bending term dominated.
    pub bending_at_peak: usize,
    /// Bonds broken when the test ended.
    pub broken: usize,
    /// Bonds of the block.
    pub bonds: usize,
    /// The stress at each break, Pa, in order.
    pub stresses: Vec<f64>,
}

/// The periodic block of a [`Lattice`].
#[derive(Debug, Clone)]
pub struct Block<'a> {
    lattice: &'a Lattice,
    cells: [usize; 3],
    sites: usize,
    bonds: Vec<BlockBond>,
    volume: f64,
}

/// Site `sub` of cell (i, j, k), counted with periodic wrap.
fn site(cells: [usize; 3], c: [i64; 3], sub: usize) -> usize {
    let w = |v: i64, n: usize| v.rem_euclid(n as i64) as usize;
    ((w(c[2], cells[2]) * cells[1] + w(c[1], cells[1])) * cells[0] + w(c[0], cells[0])) * 2 + sub
}

impl<'a> Block<'a> {
    /// The block of `cells` (each at least 2, so no bond joins a site to itself) of `lattice`.
    pub fn new(lattice: &'a Lattice, cells: [usize; 3]) -> Result<Self> {
        if cells.iter().any(|&n| !(2..=64).contains(&n)) {
            return Err(Error::InvalidInput(format!(
                "a block of {cells:?} cells is invalid: expected 2 to 64 cells along each lattice vector"
            )));
        }
        let a = lattice.spacing;
        let (_, v) = geometry(a);
        let local = element(lattice, a);
        let scale = SMatrix::<f64, 12, 12>::from_diagonal(&SVector::from_fn(|i, _| {
            if i % 6 < 3 { a } else { 1.0 }
        }));
        let cell_bonds = bonds(a);
        let mut out = Vec::new();
        for k in 0..cells[2] as i64 {
            for j in 0..cells[1] as i64 {
                for i in 0..cells[0] as i64 {
                    for b in &cell_bonds {
                        let m = b.image.map(i64::from);
                        let lam = frame(b.rest / a);
                        let mut t = SMatrix::<f64, 12, 12>::zeros();
                        for q in 0..4 {
                            t.fixed_view_mut::<3, 3>(3 * q, 3 * q).copy_from(&lam);
                        }
                        let strain_map = SMatrix::<f64, 3, 6>::from_fn(|r, c| {
                            let mut e = [0.0; 6];
                            e[c] = 1.0;
                            (strain_tensor(&e) * b.rest)[r] / a
                        });
                        out.push(BlockBond {
                            s: site(cells, [i, j, k], b.s),
                            t: site(cells, [i + m[0], j + m[1], k + m[2]], b.t),
                            rest: b.rest,
                            k: scale * t.transpose() * local * t * scale,
                            strain_map,
                        });
                    }
                }
            }
        }
        let n = (cells[0] * cells[1] * cells[2]) as f64;
        Ok(Self {
            lattice,
            cells,
            sites: 2 * cells[0] * cells[1] * cells[2],
            bonds: out,
            volume: n * v[0].dot(v[1].cross(v[2])),
        })
    }

    /// Bonds of the block.
    pub fn len(&self) -> usize {
        self.bonds.len()
    }

    /// Whether the block has no bond (never: it has 12 per cell).
    pub fn is_empty(&self) -> bool {
        self.bonds.is_empty()
    }

    /// The block's cells along a1, a2 and c.
    pub fn cells(&self) -> [usize; 3] {
        self.cells
    }

    /// The end dofs of bond `b` from the unknowns `x` (sites' u / a and phi, then the strains).
    fn ends(&self, b: &BlockBond, x: &[f64]) -> SVector<f64, 12> {
        let e = SVector::<f64, 6>::from_column_slice(&x[6 * self.sites..]);
        let mut d = SVector::<f64, 12>::zeros();
        d.fixed_rows_mut::<6>(0)
            .copy_from_slice(&x[6 * b.s..6 * b.s + 6]);
        d.fixed_rows_mut::<6>(6)
            .copy_from_slice(&x[6 * b.t..6 * b.t + 6]);
        let moved = b.strain_map * e;
        for r in 0..3 {
            d[6 + r] += moved[r];
        }
        d
    }

    /// y = K x over the intact bonds (the energy's gradient).
    fn apply(&self, intact: &[bool], x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        let strains = 6 * self.sites;
        for (b, _) in self.bonds.iter().zip(intact).filter(|(_, ok)| **ok) {
            let f = b.k * self.ends(b, x);
            for r in 0..6 {
                y[6 * b.s + r] += f[r];
                y[6 * b.t + r] += f[6 + r];
            }
            let back = b.strain_map.transpose() * f.fixed_rows::<3>(6);
            for r in 0..6 {
                y[strains + r] += back[r];
            }
        }
    }

    /// The diagonal of K over the intact bonds.
    fn diagonal(&self, intact: &[bool]) -> Vec<f64> {
        let mut d = vec![0.0; 6 * self.sites + 6];
        let strains = 6 * self.sites;
        for (b, _) in self.bonds.iter().zip(intact).filter(|(_, ok)| **ok) {
            for r in 0..6 {
                d[6 * b.s + r] += b.k[(r, r)];
                d[6 * b.t + r] += b.k[(6 + r, 6 + r)];
            }
            let kjj = b.k.fixed_view::<3, 3>(6, 6);
            let m = b.strain_map.transpose() * kjj * b.strain_map;
            for r in 0..6 {
                d[strains + r] += m[(r, r)];
            }
        }
        d
    }

    /// Equilibrium under the unit strain along Voigt component `pulled`, from the guess `x`:
    /// conjugate gradients on every other unknown. A tiny tie of each site to its place
    /// (1e-10 of the mean diagonal) removes the translations and the loose pieces of a broken
    /// block without changing the loaded ones.
    fn solve(&self, intact: &[bool], pulled: usize, x: &mut [f64]) -> Result<()> {
        let n = x.len();
        let fixed = 6 * self.sites + pulled;
        x[fixed] = 1.0;
        let diag = self.diagonal(intact);
        let tie = 1e-10 * diag.iter().sum::<f64>() / n as f64;
        let op = |v: &[f64], out: &mut [f64]| {
            self.apply(intact, v, out);
            for (i, o) in out.iter_mut().enumerate().take(6 * self.sites) {
                *o += tie * v[i];
            }
        };
        let mut r = vec![0.0; n];
        op(x, &mut r);
        r.iter_mut().for_each(|v| *v = -*v);
        r[fixed] = 0.0;
        let pre: Vec<f64> = (0..n)
            .map(|i| 1.0 / (diag[i] + if i < 6 * self.sites { tie } else { 0.0 }).max(1e-300))
            .collect();
        let mut z: Vec<f64> = r.iter().zip(&pre).map(|(a, b)| a * b).collect();
        let mut p = z.clone();
        let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        let norm0 = {
            let mut unit = vec![0.0; n];
            unit[fixed] = 1.0;
            let mut f = vec![0.0; n];
            op(&unit, &mut f);
            f.iter().map(|v| v * v).sum::<f64>().sqrt()
        };
        let mut q = vec![0.0; n];
        for _ in 0..20 * n {
            let res = r.iter().map(|v| v * v).sum::<f64>().sqrt();
            if res <= 1e-11 * norm0 {
                return Ok(());
            }
            op(&p, &mut q);
            q[fixed] = 0.0;
            let pq: f64 = p.iter().zip(&q).map(|(a, b)| a * b).sum();
            let alpha = rz / pq;
            for i in 0..n {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
            }
            z.iter_mut()
                .zip(r.iter().zip(&pre))
                .for_each(|(z, (r, m))| *z = r * m);
            let next: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
            let beta = next / rz;
            rz = next;
            p.iter_mut().zip(&z).for_each(|(p, z)| *p = z + beta * *p);
        }
        Err(Error::InvalidInput(
            "the block's equilibrium did not converge: it has a loose piece that the tie cannot hold".into(),
        ))
    }

    /// The stress along the pulled component of the solution `x`, Pa (the energy's derivative
    /// by that strain over the volume).
    fn stress(&self, intact: &[bool], pulled: usize, x: &[f64]) -> f64 {
        let mut y = vec![0.0; x.len()];
        self.apply(intact, x, &mut y);
        y[6 * self.sites + pulled] / self.volume
    }

    /// Bond `b`'s axial strain and rule angle per unit load in the solution `x`: the engine's
    /// measures at 1e-6 of it, over 1e-6.
    fn measures(&self, b: &BlockBond, x: &[f64]) -> (f64, f64) {
        const H: f64 = 1e-6;
        let a = self.lattice.spacing;
        let d = self.ends(b, x) * H;
        let x0 = b.rest / a;
        let y0 = x0.any_orthonormal_vector();
        let v = |o: usize| DVec3::new(d[o], d[o + 1], d[o + 2]);
        let (turn_i, turn_j) = (DQuat::from_scaled_axis(v(3)), DQuat::from_scaled_axis(v(9)));
        let g = BeamGeometry {
            chord: b.rest + (v(6) - v(0)) * a,
            e_i: turn_i * x0,
            y_i: turn_i * y0,
            e_j: turn_j * x0,
            y_j: turn_j * y0,
        };
        let r = beam_bond(&g, a, &self.lattice.stiffness);
        (
            r.strain / H,
            self.lattice.beams.breaking_angle.angle(&g, &r) / H,
        )
    }

    /// The smallest load at which a bond of unit-load measures `(s, t)` and thresholds `th`
    /// breaks, with its mode; `None` if no load up to 1e3 breaks it.
    fn critical(&self, (s, t): (f64, f64), th: (f64, f64)) -> Option<(f64, BreakMode)> {
        let tension_only = self.lattice.beams.tension_only;
        let at = |l: f64| breaking_rule(l * s, l * t, th.0, th.1, tension_only);
        let mut hi = 1e-6;
        while at(hi).is_none() {
            hi *= 2.0;
            if hi > 1e3 {
                return None;
            }
        }
        let mut lo = hi / 2.0;
        while hi - lo > 1e-12 * hi {
            let mid = 0.5 * (lo + hi);
            if at(mid).is_some() {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        at(hi).map(|m| (hi, m))
    }

    /// The quasi-static tension test along Voigt axis `pulled` (0 = a1, 2 = c) with each bond's
    /// thresholds `(eps_th, theta_th)` in block bond order.
    pub fn tension(&self, pulled: usize, thresholds: &[(f64, f64)]) -> Result<BlockTest> {
        if thresholds.len() != self.bonds.len() || pulled > 2 {
            return Err(Error::InvalidInput(format!(
                "a tension test along {pulled} with {} thresholds for {} bonds: expected an axis \
                 0-2 and one pair per bond",
                thresholds.len(),
                self.bonds.len()
            )));
        }
        let mut intact = vec![true; self.bonds.len()];
        let mut x = vec![0.0; 6 * self.sites + 6];
        self.solve(&intact, pulled, &mut x)?;
        let young = self.stress(&intact, pulled, &x);
        let mut test = BlockTest {
            young,
            strength: 0.0,
            strain_at_peak: 0.0,
            broken_at_peak: 0,
            bending_at_peak: 0,
            broken: 0,
            bonds: self.bonds.len(),
            stresses: Vec::new(),
        };
        let mut bending = 0;
        loop {
            let unit = self.stress(&intact, pulled, &x);
            if unit < 1e-6 * young {
                break;
            }
            let next = self
                .bonds
                .iter()
                .enumerate()
                .filter(|(k, _)| intact[*k])
                .filter_map(|(k, b)| {
                    self.critical(self.measures(b, &x), thresholds[k])
                        .map(|(l, m)| (l, m, k))
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let Some((load, mode, k)) = next else { break };
            intact[k] = false;
            bending += usize::from(mode == BreakMode::Bending);
            let stress = load * unit;
            test.stresses.push(stress);
            test.broken += 1;
            if stress > test.strength {
                test.strength = stress;
                test.strain_at_peak = load;
                test.broken_at_peak = test.broken;
                test.bending_at_peak = bending;
            }
            if stress < 0.5 * test.strength {
                break;
            }
            self.solve(&intact, pulled, &mut x)?;
        }
        Ok(test)
    }

    /// [`Block::tension`] with thresholds drawn from the bonds' Weibull law and `seed`.
    pub fn tension_drawn(&self, pulled: usize, seed: u64) -> Result<BlockTest> {
        let law = ThresholdLaw::of(&self.lattice.beams);
        let th = crate::dem::laws::thresholds::draw_thresholds(&law, self.bonds.len(), seed)?;
        self.tension(pulled, &th)
    }
}
