//! Fragments: connected components of particles over intact bonds (MODEL.md section 4).
//!
//! A lone particle is a fragment. Masses are normalised by the sample mass M. With the
//! normalised masses m_f: m_1st = max m_f; m_k = sum_f m_f^k - m_1st^k; m_21 = m_2 / m_1
//! (0 when the largest fragment is the whole sample).

use glam::DVec3;

/// Union-find with path halving and union by size.
#[derive(Debug, Clone)]
pub struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    /// `n` singletons.
    pub fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    /// Representative of `a`'s set.
    pub fn find(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let g = self.parent[self.parent[a as usize] as usize];
            self.parent[a as usize] = g;
            a = g;
        }
        a
    }

    /// Merges the sets of `a` and `b`.
    pub fn union(&mut self, a: u32, b: u32) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
    }
}

/// One fragment.
#[derive(Debug, Clone, PartialEq)]
pub struct Fragment {
    /// Its particles, ascending.
    pub particles: Vec<u32>,
    /// Mass, kg.
    pub mass: f64,
    /// Mass divided by the sample mass.
    pub mass_fraction: f64,
    /// Centre of mass, m.
    pub com: DVec3,
    /// Centre-of-mass velocity, m/s.
    pub velocity: DVec3,
}

/// Fragments, largest first (ties broken by the lowest particle index), from the intact bonds.
pub fn find_fragments(
    mass: &[f64],
    x: &[DVec3],
    v: &[DVec3],
    intact_bonds: impl IntoIterator<Item = (u32, u32)>,
) -> Vec<Fragment> {
    let n = mass.len();
    let mut uf = UnionFind::new(n);
    for (i, j) in intact_bonds {
        uf.union(i, j);
    }
    let mut index = vec![u32::MAX; n];
    let mut frags: Vec<Fragment> = Vec::new();
    for p in 0..n as u32 {
        let root = uf.find(p) as usize;
        if index[root] == u32::MAX {
            index[root] = frags.len() as u32;
            frags.push(Fragment {
                particles: Vec::new(),
                mass: 0.0,
                mass_fraction: 0.0,
                com: DVec3::ZERO,
                velocity: DVec3::ZERO,
            });
        }
        let f = &mut frags[index[root] as usize];
        let m = mass[p as usize];
        f.particles.push(p);
        f.mass += m;
        f.com += m * x[p as usize];
        f.velocity += m * v[p as usize];
    }
    let total: f64 = mass.iter().sum();
    for f in &mut frags {
        f.com /= f.mass;
        f.velocity /= f.mass;
        f.mass_fraction = f.mass / total;
    }
    frags.sort_by(|a, b| {
        b.mass
            .total_cmp(&a.mass)
            .then(a.particles[0].cmp(&b.particles[0]))
    });
    frags
}

/// The paper's fragment-mass moments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FragmentStats {
    /// Number of fragments.
    pub count: usize,
    /// Largest fragment mass / M.
    pub largest: f64,
    /// m_1 = sum m_f - m_1st.
    pub m1: f64,
    /// m_2 = sum m_f^2 - m_1st^2.
    pub m2: f64,
    /// m_21 = m_2 / m_1 (0 without other fragments).
    pub m21: f64,
}

impl FragmentStats {
    /// Statistics of normalised fragment masses (any order).
    pub fn from_fractions(fractions: impl IntoIterator<Item = f64>) -> Self {
        let (mut count, mut largest, mut s1, mut s2) = (0, 0.0f64, 0.0, 0.0);
        for m in fractions {
            count += 1;
            largest = largest.max(m);
            s1 += m;
            s2 += m * m;
        }
        let m1 = s1 - largest;
        let m2 = s2 - largest * largest;
        Self {
            count,
            largest,
            m1,
            m2,
            m21: if m1 > 0.0 { m2 / m1 } else { 0.0 },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frags(n: usize, bonds: &[(u32, u32)]) -> Vec<Fragment> {
        let mass = vec![1.0; n];
        let x: Vec<DVec3> = (0..n).map(|k| DVec3::new(k as f64, 0.0, 0.0)).collect();
        let v = vec![DVec3::Z; n];
        find_fragments(&mass, &x, &v, bonds.iter().copied())
    }

    #[test]
    fn chain_with_a_gap_and_a_lone_particle() {
        // 0-1-2   3-4   5
        let f = frags(6, &[(0, 1), (1, 2), (3, 4)]);
        assert_eq!(f.len(), 3);
        assert_eq!(f[0].particles, vec![0, 1, 2]);
        assert_eq!(f[1].particles, vec![3, 4]);
        assert_eq!(f[2].particles, vec![5]);
        assert!((f[0].mass_fraction - 0.5).abs() < 1e-15);
        assert!((f[0].com.x - 1.0).abs() < 1e-15);
        assert_eq!(f[1].velocity, DVec3::Z);
        let s = FragmentStats::from_fractions(f.iter().map(|f| f.mass_fraction));
        // m_1 = 1/3 + 1/6 = 1/2, m_2 = 1/9 + 1/36 = 5/36, m_21 = 5/18.
        assert!((s.m1 - 0.5).abs() < 1e-15);
        assert!((s.m21 - 5.0 / 18.0).abs() < 1e-15);
        assert_eq!(s.count, 3);
    }

    #[test]
    fn cycle_is_one_fragment_and_whole_sample_has_zero_m21() {
        let f = frags(4, &[(0, 1), (1, 2), (2, 3), (3, 0)]);
        assert_eq!(f.len(), 1);
        let s = FragmentStats::from_fractions(f.iter().map(|f| f.mass_fraction));
        assert_eq!((s.largest, s.m21), (1.0, 0.0));
    }

    #[test]
    fn no_bonds_all_singletons() {
        let f = frags(5, &[]);
        assert_eq!(f.len(), 5);
        let s = FragmentStats::from_fractions(f.iter().map(|f| f.mass_fraction));
        assert!((s.largest - 0.2).abs() < 1e-15);
        assert!((s.m21 - 0.2).abs() < 1e-15);
    }
}
