//! Statistics of a generated sample, printed by `shatter sample` and written as `sample.json`
//! beside the sample's CSV files: elements, bonds, coordination, labels, bond lengths per
//! label, phase volume fractions, crystallites, packing.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::sphere_volume;
use super::{BondLabel, Phase, Sample};
use crate::{Error, Result};

/// Numbers that describe a sample's structure.
#[derive(Debug, Clone, Serialize)]
pub struct SampleStats {
    /// `crystalline`, `amorphous` or `multiphase`.
    pub kind: String,
    /// Radius of the sample sphere, m.
    pub radius_m: f64,
    /// Generator seed (null for a lattice).
    pub seed: Option<u64>,
    /// Particles N^p.
    pub n_particles: usize,
    /// Bonds N^b.
    pub n_bonds: usize,
    /// N^b / N^p.
    pub bonds_per_particle: f64,
    /// Sum of particle volumes over the sphere's volume.
    pub packing_fraction: f64,
    /// Mean bond rest length, m.
    pub mean_bond_length_m: f64,
    /// Mean bond rest length over the mean element diameter.
    pub mean_bond_length_diameters: f64,
    /// Particles per number of bonds: `coordination_histogram[k]` particles have k bonds.
    pub coordination_histogram: Vec<usize>,
    /// Bonds per label.
    pub label_counts: BTreeMap<String, usize>,
    /// Bonds of each label per element of the whole sample.
    pub bonds_per_element_by_label: BTreeMap<String, f64>,
    /// Mean rest length of each label's bonds, m (labels with bonds only).
    pub mean_bond_length_by_label_m: BTreeMap<String, f64>,
    /// Mean rest length of each label's bonds over the mean element diameter.
    pub mean_bond_length_by_label_diameters: BTreeMap<String, f64>,
    /// Volume fraction of the sphere each phase occupies (a single-phase sample: 1; a
    /// multiphase one: the grains' polyhedra against the rest).
    pub phase_volume_fractions: BTreeMap<String, f64>,
    /// The crystallites of a multiphase sample.
    pub crystallites: Option<Crystallites>,
    /// Particles per phase.
    pub phase_counts: BTreeMap<String, usize>,
    /// Generation wall-clock time, s.
    pub generation_time_s: f64,
    /// Generator-specific numbers (packing diagnostics, grains).
    pub generator: serde_json::Value,
}

/// The crystallites of a multiphase sample, as the paper counts them: those that the sample's
/// surface does not cut.
#[derive(Debug, Clone, Serialize)]
pub struct Crystallites {
    /// Crystallites with elements in the sample.
    pub in_sample: usize,
    /// Crystallites the sample's surface does not cut: every vertex of the grain inside the
    /// sphere.
    pub whole: usize,
    /// Grain ids of the whole crystallites.
    pub whole_ids: Vec<usize>,
    /// Mean elements of a whole crystallite.
    pub mean_elements: f64,
    /// Mean bonds with both ends in one whole crystallite.
    pub mean_bonds_inside: f64,
    /// `mean_bonds_inside / mean_elements`.
    pub bonds_per_element_inside: f64,
    /// Mean bonds with at least one end in a whole crystallite (its own and its interface).
    pub mean_bonds_touching: f64,
    /// `mean_bonds_touching / mean_elements`.
    pub bonds_per_element_touching: f64,
}

impl Crystallites {
    /// Counts the crystallites (grain ids >= 0) of `sample`; `whole[g]` says whether the
    /// surface leaves grain g whole.
    pub fn measure(sample: &Sample, whole: &[bool]) -> Self {
        let n = whole.len();
        let mut elements = vec![0usize; n];
        let mut inside = vec![0usize; n];
        let mut touching = vec![0usize; n];
        for g in sample.grain.iter().filter(|g| **g >= 0) {
            elements[*g as usize] += 1;
        }
        for b in &sample.bonds {
            let (gi, gj) = (sample.grain[b.i as usize], sample.grain[b.j as usize]);
            if gi >= 0 && gi == gj {
                inside[gi as usize] += 1;
                touching[gi as usize] += 1;
                continue;
            }
            for g in [gi, gj].into_iter().filter(|g| *g >= 0) {
                touching[g as usize] += 1;
            }
        }
        let whole: Vec<usize> = (0..n).filter(|&g| elements[g] > 0 && whole[g]).collect();
        let mean = |v: &[usize]| {
            whole.iter().map(|&g| v[g]).sum::<usize>() as f64 / whole.len().max(1) as f64
        };
        let per = |v: &[usize]| mean(v) / mean(&elements).max(f64::MIN_POSITIVE);
        Self {
            in_sample: elements.iter().filter(|e| **e > 0).count(),
            whole: whole.len(),
            whole_ids: whole.clone(),
            mean_elements: mean(&elements),
            mean_bonds_inside: mean(&inside),
            bonds_per_element_inside: per(&inside),
            mean_bonds_touching: mean(&touching),
            bonds_per_element_touching: per(&touching),
        }
    }
}

impl SampleStats {
    /// Measures `sample`, a sphere of `radius` (m) about the origin.
    pub fn measure(sample: &Sample, kind: &str, radius: f64, seed: Option<u64>) -> Self {
        let n = sample.len();
        let mut deg = vec![0usize; n];
        let mut labels: BTreeMap<String, usize> = BondLabel::ALL
            .iter()
            .map(|l| (l.as_str().to_string(), 0))
            .collect();
        let mut length = 0.0;
        let mut label_length: BTreeMap<String, f64> = BTreeMap::new();
        for b in &sample.bonds {
            deg[b.i as usize] += 1;
            deg[b.j as usize] += 1;
            *labels.entry(b.label.as_str().to_string()).or_default() += 1;
            let l = sample.rest_length(b);
            length += l;
            *label_length
                .entry(b.label.as_str().to_string())
                .or_default() += l;
        }
        let max_deg = deg.iter().copied().max().unwrap_or(0);
        let mut hist = vec![0usize; max_deg + 1];
        for d in deg {
            hist[d] += 1;
        }
        let mut phases: BTreeMap<String, usize> = [Phase::Crystalline, Phase::Amorphous]
            .iter()
            .map(|p| (p.as_str().to_string(), 0))
            .collect();
        for p in &sample.phase {
            *phases.entry(p.as_str().to_string()).or_default() += 1;
        }
        let volume: f64 = sample.radius.iter().copied().map(sphere_volume).sum();
        let sphere = sphere_volume(radius);
        let mean_d = 2.0 * sample.radius.iter().sum::<f64>() / n.max(1) as f64;
        let nb = sample.bonds.len();
        let mean_len = length / nb.max(1) as f64;
        let label_mean: BTreeMap<String, f64> = label_length
            .iter()
            .map(|(l, sum)| (l.clone(), sum / labels[l] as f64))
            .collect();
        let present: Vec<&String> = phases
            .iter()
            .filter(|(_, c)| **c > 0)
            .map(|(p, _)| p)
            .collect();
        let phase_volume_fractions = match present.as_slice() {
            [only] => [((*only).clone(), 1.0)].into(),
            _ => BTreeMap::new(),
        };
        Self {
            kind: kind.to_string(),
            radius_m: radius,
            seed,
            n_particles: n,
            n_bonds: nb,
            bonds_per_particle: nb as f64 / n.max(1) as f64,
            packing_fraction: volume / sphere,
            mean_bond_length_m: mean_len,
            mean_bond_length_diameters: mean_len / mean_d,
            coordination_histogram: hist,
            bonds_per_element_by_label: labels
                .iter()
                .map(|(l, c)| (l.clone(), *c as f64 / n.max(1) as f64))
                .collect(),
            mean_bond_length_by_label_diameters: label_mean
                .iter()
                .map(|(l, m)| (l.clone(), m / mean_d))
                .collect(),
            mean_bond_length_by_label_m: label_mean,
            label_counts: labels,
            phase_counts: phases,
            phase_volume_fractions,
            crystallites: None,
            generation_time_s: 0.0,
            generator: serde_json::Value::Null,
        }
    }

    /// Writes `sample.json` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join("sample.json");
        let text = serde_json::to_string_pretty(self).expect("stats always serialise");
        std::fs::write(&path, text + "\n").map_err(|e| Error::io(&path, e))
    }

    /// A few human-readable lines.
    pub fn describe(&self) -> String {
        let labels: Vec<String> = self
            .label_counts
            .iter()
            .filter(|(_, c)| **c > 0)
            .map(|(l, c)| {
                format!(
                    "{l} {c} ({:.3} per element, {:.3} d)",
                    self.bonds_per_element_by_label[l], self.mean_bond_length_by_label_diameters[l]
                )
            })
            .collect();
        let phases: Vec<String> = self
            .phase_volume_fractions
            .iter()
            .map(|(p, f)| format!("{p} {f:.3}"))
            .collect();
        let mut text = format!(
            "{} sample: radius {:.3} mm, {} particles, {} bonds ({:.3} per particle)\n\
             packing fraction {:.4}, mean bond length {:.4} mm ({:.3} diameters)\n\
             bonds by label: {}\nphase volume fractions: {}",
            self.kind,
            self.radius_m * 1e3,
            self.n_particles,
            self.n_bonds,
            self.bonds_per_particle,
            self.packing_fraction,
            self.mean_bond_length_m * 1e3,
            self.mean_bond_length_diameters,
            labels.join(", "),
            phases.join(", "),
        );
        if let Some(c) = &self.crystallites {
            text.push_str(&format!(
                "\nwhole crystallites: {} of {} (mean {:.0} elements, {:.0} bonds inside, {:.2} per \
                 element; {:.2} per element with their interfaces)",
                c.whole,
                c.in_sample,
                c.mean_elements,
                c.mean_bonds_inside,
                c.bonds_per_element_inside,
                c.bonds_per_element_touching
            ));
        }
        text.push_str(&format!("\ngenerated in {:.1} s", self.generation_time_s));
        text
    }
}
