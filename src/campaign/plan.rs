//! The run list of a campaign and its shards.
//!
//! Every run is one (sample, energy, realization). The list is sorted by sample name, then
//! energy, then realization; a run's index in it is its `run_index`. Shard `I/N` holds the runs
//! whose index is `I` modulo `N`, so the shards are disjoint, cover the campaign, and each mixes
//! all energies.

use std::str::FromStr;

use super::hash::run_seed;
use super::spec::Campaign;
use crate::Error;

/// One run of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRun {
    /// Position in the sorted run list.
    pub index: usize,
    /// Index of the sample in [`Campaign::samples`].
    pub sample: usize,
    /// Collision energy K, J.
    pub energy_j: f64,
    /// Realization at this energy, 0-based.
    pub realization: u32,
    /// Realization seed ([`run_seed`]).
    pub seed: u64,
}

/// The sorted run list of `c`.
pub fn plan(c: &Campaign) -> Vec<PlannedRun> {
    let mut order: Vec<usize> = (0..c.samples.len()).collect();
    order.sort_by(|&a, &b| c.samples[a].name.cmp(&c.samples[b].name));
    let mut runs = Vec::with_capacity(c.run_count());
    for k in order {
        let s = &c.samples[k];
        for &energy_j in &s.energies_j {
            for realization in 0..s.realizations_for(energy_j) {
                runs.push(PlannedRun {
                    index: runs.len(),
                    sample: k,
                    energy_j,
                    realization,
                    seed: run_seed(c.seed, &s.name, energy_j, realization),
                });
            }
        }
    }
    runs
}

/// A deterministic 1/N of a campaign: `--shard I/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// I, 0-based.
    pub index: u32,
    /// N.
    pub count: u32,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Whether run `run_index` belongs to this shard.
    pub fn contains(&self, run_index: usize) -> bool {
        run_index % self.count as usize == self.index as usize
    }
}

impl FromStr for Shard {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        let bad = || {
            Error::InvalidInput(format!(
                "shard `{s}` is invalid: expected I/N with 0 <= I < N, e.g. 0/4 (the SLURM \
                 array index over the number of tasks)"
            ))
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u32 = i.trim().parse().map_err(|_| bad())?;
        let count: u32 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn plan_is_sorted_and_shards_partition_it() {
        let c = Campaign::from_toml_str(
            "seed = 1\nrealizations = 3\n[[samples]]\nname = \"b\"\nkind = \"crystalline\"\n\
             radius_mm = 1\nenergies_j = [2, 1]\n[[samples]]\nname = \"a\"\n\
             kind = \"crystalline\"\nradius_mm = 1\nenergies_j = [5]\nrealizations = 1\n",
            Path::new("c.toml"),
        )
        .unwrap();
        let runs = plan(&c);
        let keys: Vec<_> = runs
            .iter()
            .map(|r| (c.samples[r.sample].name.as_str(), r.energy_j, r.realization))
            .collect();
        assert_eq!(keys[0], ("a", 5.0, 0));
        assert_eq!(keys[1], ("b", 1.0, 0));
        assert_eq!(keys[6], ("b", 2.0, 2));
        assert_eq!(runs.len(), 7);
        let shards: Vec<Shard> = ["0/3", "1/3", "2/3"].map(|s| s.parse().unwrap()).to_vec();
        for r in &runs {
            assert_eq!(shards.iter().filter(|s| s.contains(r.index)).count(), 1);
        }
        for bad in ["3/3", "1", "a/2", "0/0", "-1/2"] {
            let e = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }
}
