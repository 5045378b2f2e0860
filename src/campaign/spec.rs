//! The campaign file (TOML) and its resolution into a [`Campaign`].
//!
//! ```toml
//! seed = 1                  # base seed of the whole campaign (required)
//! realizations = 30         # per energy, unless a sample says otherwise
//! params = "params.toml"    # optional; Table I defaults otherwise
//! max_time_us = 400         # optional; overrides run.max_time_s for every sample
//! orientation = "0,0,0"     # optional; "rx,ry,rz" degrees, as `shatter impact --orientation`
//! angle_deg = 0             # optional; degrees from the plate normal, as `--angle-deg`
//!
//! [[samples]]
//! kind = "crystalline"      # or "amorphous", "multiphase"; or sample = "path/to/folder"
//! radius_mm = 12.7          # with kind
//! sample_seed = 4           # with kind: seeds the generator (the hcp lattice ignores it)
//! lattice_rotation = "0,0,0"  # crystalline only, as `shatter sample crystalline`
//! energies_j = [40, 50, 58] # a list, or a range:
//! # energies_j = { from = 40, to = 200, count = 9 }                    linear, ends included
//! # energies_j = { from = 40, to = 200, count = 9, spacing = "log" }    geometric
//! name = "xtal"             # optional; default "<kind>-<radius>mm[-seed<sample_seed>]", or
//!                           # the folder's name; letters, digits, '.', '_', '-'
//! realizations = 10         # optional per-sample override
//! realizations_at = { 58 = 6, "62.5" = 6 }  # optional: more (or fewer) at some energies
//! orientation = "0,30,0"    # optional per-sample override
//! angle_deg = 30            # optional per-sample override (an oblique impact)
//! max_time_us = 300         # optional per-sample override
//! params = "other.toml"     # optional per-sample parameter file (instead of the campaign's)
//!
//! [[samples]]               # a sample of crushing tests, as `shatter crush`: no energies
//! kind = "crystalline"
//! radius_mm = 2
//! test = "crush"            # "impact" (the default) or "crush"
//! realizations = 20         # tests, each with its own seed (Weibull thresholds)
//! speed_m_s = 0.2           # optional, crush only; as `shatter crush --speed-m-s`
//! max_displacement_mm = 0.4 # optional, crush only (default a tenth of the diameter)
//! stop_force_fraction = 0.2 # optional, crush only
//! ```
//!
//! A crushing sample's runs carry the energy 0 in their key (sample, energy, realization); its
//! platens have static friction, as `shatter crush` without `--viscous-friction`. The
//! campaign-wide `angle_deg` and `max_time_us` apply to impacts only.
//!
//! Relative paths (`params`, `sample`) are taken from the campaign file's folder. Unknown keys
//! are rejected by name; every other problem names the sample and the key.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::energies::energies;
use crate::crush::{CrushSettings, DEFAULT_SPEED_M_S, DEFAULT_STOP_FORCE_FRACTION};
use crate::params::Params;
use crate::sample::orientation::parse_orientation;
use crate::{Error, Result};

/// A generated microstructure (the paper's three sample types).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SampleKind {
    /// hcp sphere (type I).
    Crystalline,
    /// Random packing (type II).
    Amorphous,
    /// Crystallites in an amorphous matrix (type III).
    Multiphase,
}

impl SampleKind {
    /// The name used in files and in the database.
    pub fn as_str(self) -> &'static str {
        match self {
            SampleKind::Crystalline => "crystalline",
            SampleKind::Amorphous => "amorphous",
            SampleKind::Multiphase => "multiphase",
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CampaignFile {
    seed: u64,
    realizations: Option<u32>,
    params: Option<PathBuf>,
    max_time_us: Option<f64>,
    orientation: Option<String>,
    angle_deg: Option<f64>,
    samples: Vec<SampleEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SampleEntry {
    name: Option<String>,
    kind: Option<SampleKind>,
    sample: Option<PathBuf>,
    radius_mm: Option<f64>,
    sample_seed: Option<u64>,
    lattice_rotation: Option<String>,
    energies_j: Option<toml::Value>,
    realizations: Option<u32>,
    realizations_at: Option<toml::Table>,
    orientation: Option<String>,
    angle_deg: Option<f64>,
    max_time_us: Option<f64>,
    params: Option<PathBuf>,
    test: Option<Test>,
    speed_m_s: Option<f64>,
    max_displacement_mm: Option<f64>,
    stop_force_fraction: Option<f64>,
}

/// What a sample's runs are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Test {
    /// The impact on the plate at the sample's energies.
    #[default]
    Impact,
    /// The crushing test between two platens.
    Crush,
}

impl Test {
    /// The name used in files and in the database.
    pub fn as_str(self) -> &'static str {
        match self {
            Test::Impact => "impact",
            Test::Crush => "crush",
        }
    }
}

/// How a crushing sample's tests load it (see [`crate::crush::CrushSettings`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CrushSpec {
    /// Speed of the upper platen, m/s.
    pub speed_m_s: f64,
    /// Platen travel at which a test ends, mm (default: a tenth of the diameter).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_displacement_mm: Option<f64>,
    /// A test ends once the force falls below this fraction of its peak.
    pub stop_force_fraction: f64,
}

impl CrushSpec {
    /// The settings of `shatter crush` that these are (static friction at the platens).
    pub fn settings(&self) -> CrushSettings {
        CrushSettings {
            speed_m_s: self.speed_m_s,
            max_displacement_m: self.max_displacement_mm.map(|d| d * 1e-3),
            stop_force_fraction: self.stop_force_fraction,
            static_friction: true,
        }
    }
}

/// Where a sample comes from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum SampleSource {
    /// Generated by `kind`.
    Generated {
        /// The generator.
        kind: SampleKind,
        /// Sphere radius, mm.
        radius_mm: f64,
        /// Seed of the generator (unused by the hcp lattice).
        sample_seed: u64,
        /// Extra lattice rotation "rx,ry,rz" (crystalline only).
        lattice_rotation: String,
    },
    /// Read from a sample folder. The path is not part of the fingerprint (the content is).
    Folder {
        /// The folder, as resolved from the campaign file.
        #[serde(skip)]
        folder: PathBuf,
    },
}

/// One resolved sample of a campaign and the runs asked of it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampleSpec {
    /// Unique name in the campaign.
    pub name: String,
    /// `crystalline`, `amorphous`, `multiphase`, or `folder`.
    pub kind: String,
    /// Collision energies, J, ascending, distinct.
    pub energies_j: Vec<f64>,
    /// Realizations per energy.
    pub realizations: u32,
    /// Energies (J) that have another number of realizations, ascending (left out of the
    /// fingerprint when empty, so campaigns without it keep theirs).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub realizations_at: Vec<(f64, u32)>,
    /// Orientation "rx,ry,rz" (degrees about fixed axes) applied before impact.
    pub orientation: String,
    /// Angle of the velocity from the plate normal, degrees (0: head-on; left out of the
    /// fingerprint then, so head-on campaigns keep theirs).
    #[serde(skip_serializing_if = "is_head_on")]
    pub angle_deg: f64,
    /// How the sample is made.
    pub source: SampleSource,
    /// Crushing tests instead of impacts (`None`: impacts, and no key in the fingerprint, so
    /// impact campaigns keep theirs). Its `energies_j` is then `[0]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crush: Option<CrushSpec>,
    /// The parameters of this sample's runs (the campaign's, with its `max_time_us`).
    pub params: Params,
}

impl SampleSpec {
    /// The realizations at `energy_j`.
    pub fn realizations_for(&self, energy_j: f64) -> u32 {
        self.realizations_at
            .iter()
            .find(|(e, _)| *e == energy_j)
            .map_or(self.realizations, |&(_, n)| n)
    }

    /// What this sample's runs are.
    pub fn test(&self) -> Test {
        match self.crush {
            Some(_) => Test::Crush,
            None => Test::Impact,
        }
    }
}

/// A resolved campaign: everything that decides its results, and nothing else.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Campaign {
    /// Base seed.
    pub seed: u64,
    /// The samples, in file order.
    pub samples: Vec<SampleSpec>,
    /// The campaign's parameters (before per-sample overrides).
    pub params: Params,
}

impl Campaign {
    /// Reads and resolves a campaign file: parses it, loads its parameter file, checks every
    /// value. Samples are not generated here (see `campaign::samples`).
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Resolves campaign TOML text; `path` names it in errors and anchors relative paths.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        let bad = |message: String| Error::CampaignFile {
            path: path.to_path_buf(),
            message,
        };
        let file: CampaignFile = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let params = match &file.params {
            Some(p) => Params::load(&base.join(p))
                .map_err(|e| bad(format!("params = \"{}\": {e}", p.display())))?,
            None => Params::default(),
        };
        if file.samples.is_empty() {
            return Err(bad(
                "no [[samples]]: expected at least one sample (kind = \"crystalline\" and \
                 radius_mm, or sample = \"folder\")"
                    .into(),
            ));
        }
        let mut samples = Vec::with_capacity(file.samples.len());
        for (k, entry) in file.samples.iter().enumerate() {
            let s = resolve_sample(entry, &file, &params, base)
                .map_err(|m| bad(format!("samples[{k}]{}: {m}", label(entry))))?;
            if samples.iter().any(|o: &SampleSpec| o.name == s.name) {
                return Err(bad(format!(
                    "samples[{k}]: the name '{}' is used twice: give each sample its own `name`",
                    s.name
                )));
            }
            samples.push(s);
        }
        Ok(Self {
            seed: file.seed,
            samples,
            params,
        })
    }

    /// The resolved campaign as TOML text (stored in the database; hashed for the fingerprint).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a resolved campaign always serialises")
    }

    /// Number of runs the whole campaign asks for (a crushing sample's energy list is `[0]`).
    pub fn run_count(&self) -> usize {
        self.samples
            .iter()
            .map(|s| {
                s.energies_j
                    .iter()
                    .map(|&e| s.realizations_for(e) as usize)
                    .sum::<usize>()
            })
            .sum()
    }
}

fn label(e: &SampleEntry) -> String {
    e.name
        .as_ref()
        .map(|n| format!(" ('{n}')"))
        .unwrap_or_default()
}

fn resolve_sample(
    e: &SampleEntry,
    file: &CampaignFile,
    params: &Params,
    base: &Path,
) -> std::result::Result<SampleSpec, String> {
    let source = match (&e.kind, &e.sample) {
        (Some(_), Some(_)) => {
            return Err("`kind` and `sample` are both given: expected one of them".into());
        }
        (None, None) => {
            return Err(
                "no `kind` or `sample`: expected kind = \"crystalline\" (or \
                        \"amorphous\", \"multiphase\") with radius_mm, or sample = \"folder\""
                    .into(),
            );
        }
        (Some(kind), None) => {
            let radius_mm = e
                .radius_mm
                .ok_or_else(|| format!("kind = \"{}\" needs `radius_mm`", kind.as_str()))?;
            if !(radius_mm.is_finite() && radius_mm > 0.0) {
                return Err(format!(
                    "radius_mm = {radius_mm} is invalid: expected a finite number > 0"
                ));
            }
            let lattice_rotation = e.lattice_rotation.clone().unwrap_or_else(|| "0,0,0".into());
            if *kind != SampleKind::Crystalline && e.lattice_rotation.is_some() {
                return Err("`lattice_rotation` applies to kind = \"crystalline\" only".into());
            }
            parse_orientation(&lattice_rotation)
                .map_err(|err| format!("lattice_rotation: {err}"))?;
            SampleSource::Generated {
                kind: *kind,
                radius_mm,
                sample_seed: e.sample_seed.unwrap_or(1),
                lattice_rotation,
            }
        }
        (None, Some(folder)) => {
            for (key, given) in [
                ("radius_mm", e.radius_mm.is_some()),
                ("sample_seed", e.sample_seed.is_some()),
                ("lattice_rotation", e.lattice_rotation.is_some()),
            ] {
                if given {
                    return Err(format!(
                        "`{key}` is given with `sample`: a sample folder is used as it is"
                    ));
                }
            }
            SampleSource::Folder {
                folder: base.join(folder),
            }
        }
    };
    let name = match (&e.name, &source) {
        (Some(n), _) => n.clone(),
        (
            None,
            SampleSource::Generated {
                kind,
                radius_mm,
                sample_seed,
                ..
            },
        ) => match e.sample_seed {
            Some(_) => format!("{}-{radius_mm}mm-seed{sample_seed}", kind.as_str()),
            None => format!("{}-{radius_mm}mm", kind.as_str()),
        },
        (None, SampleSource::Folder { folder }) => folder
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sample".into()),
    };
    if name.is_empty()
        || name.starts_with('.')
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c))
    {
        return Err(format!(
            "name '{name}' is invalid: expected letters, digits, '.', '_' or '-', not starting \
             with '.' (it names a folder)"
        ));
    }
    let kind = match &source {
        SampleSource::Generated { kind, .. } => kind.as_str().to_string(),
        SampleSource::Folder { .. } => "folder".to_string(),
    };
    let test = e.test.unwrap_or_default();
    let crush = match test {
        Test::Crush => Some(crush_spec(e)?),
        Test::Impact => {
            for (key, given) in [
                ("speed_m_s", e.speed_m_s.is_some()),
                ("max_displacement_mm", e.max_displacement_mm.is_some()),
                ("stop_force_fraction", e.stop_force_fraction.is_some()),
            ] {
                if given {
                    return Err(format!(
                        "`{key}` applies to crushing tests only: add test = \"crush\""
                    ));
                }
            }
            None
        }
    };
    let energies_j = match (&e.energies_j, test) {
        (Some(_), Test::Crush) => {
            return Err(
                "`energies_j` is given with test = \"crush\": a crushing test has no \
                        collision energy (its platen speed is `speed_m_s`)"
                    .into(),
            );
        }
        (None, Test::Crush) => vec![0.0],
        (Some(v), Test::Impact) => energies(v)?,
        (None, Test::Impact) => {
            return Err(
                "no `energies_j`: expected a list of energies in J, or a range \
                            { from = 40, to = 200, count = 9 }"
                    .into(),
            );
        }
    };
    if test == Test::Crush {
        for (key, given) in [
            ("angle_deg", e.angle_deg.is_some()),
            ("max_time_us", e.max_time_us.is_some()),
        ] {
            if given {
                return Err(format!(
                    "`{key}` is given with test = \"crush\": it applies to impacts only (a \
                     crushing test ends at its maximum displacement or force drop)"
                ));
            }
        }
    }
    let realizations = e
        .realizations
        .or(file.realizations)
        .ok_or("no `realizations`: give it at the top of the file or in the sample")?;
    if !(1..=1_000_000).contains(&realizations) {
        return Err(format!(
            "realizations = {realizations} is invalid: expected 1 to 1000000"
        ));
    }
    let mut realizations_at = Vec::new();
    for (key, value) in e.realizations_at.iter().flatten() {
        if test == Test::Crush {
            return Err(
                "`realizations_at` is given with test = \"crush\": a crushing test has \
                        no energies"
                    .into(),
            );
        }
        let energy: f64 = key.parse().map_err(|_| {
            format!("realizations_at: `{key}` is not an energy in J (expected e.g. 58 = 6)")
        })?;
        if !energies_j.contains(&energy) {
            return Err(format!(
                "realizations_at: {energy} J is not one of the sample's energies_j"
            ));
        }
        let n = value
            .as_integer()
            .and_then(|n| u32::try_from(n).ok())
            .filter(|n| (1..=1_000_000).contains(n))
            .ok_or_else(|| {
                format!("realizations_at: {key} = {value} is invalid: expected 1 to 1000000")
            })?;
        if realizations_at.iter().any(|(e, _)| *e == energy) {
            return Err(format!("realizations_at: {energy} J is given twice"));
        }
        realizations_at.push((energy, n));
    }
    realizations_at.sort_by(|a, b| a.0.total_cmp(&b.0));
    let orientation = e
        .orientation
        .clone()
        .or_else(|| file.orientation.clone())
        .unwrap_or_else(|| "0,0,0".into());
    parse_orientation(&orientation).map_err(|err| format!("orientation: {err}"))?;
    let angle_deg = match test {
        Test::Impact => e.angle_deg.or(file.angle_deg).unwrap_or(0.0),
        Test::Crush => 0.0,
    };
    if !(angle_deg.is_finite() && (0.0..90.0).contains(&angle_deg)) {
        return Err(format!(
            "angle_deg = {angle_deg} is invalid: expected degrees in [0, 90) from the plate \
             normal (0 = head-on)"
        ));
    }
    let mut params = match &e.params {
        Some(p) => Params::load(&base.join(p)).map_err(|err| format!("params: {err}"))?,
        None => params.clone(),
    };
    if let Some(t) = e
        .max_time_us
        .or(file.max_time_us)
        .filter(|_| test == Test::Impact)
    {
        if !(t.is_finite() && t > 0.0) {
            return Err(format!(
                "max_time_us = {t} is invalid: expected a finite number > 0"
            ));
        }
        params.run.max_time_s = t * 1e-6;
    }
    Ok(SampleSpec {
        name,
        kind,
        energies_j,
        realizations,
        realizations_at,
        orientation,
        angle_deg,
        source,
        crush,
        params,
    })
}

/// The loading of a crushing sample, checked as `shatter crush` checks it.
fn crush_spec(e: &SampleEntry) -> std::result::Result<CrushSpec, String> {
    let spec = CrushSpec {
        speed_m_s: e.speed_m_s.unwrap_or(DEFAULT_SPEED_M_S),
        max_displacement_mm: e.max_displacement_mm,
        stop_force_fraction: e.stop_force_fraction.unwrap_or(DEFAULT_STOP_FORCE_FRACTION),
    };
    spec.settings().validate().map_err(|err| err.to_string())?;
    Ok(spec)
}

/// Whether an impact angle is head-on (the default, not written).
fn is_head_on(angle_deg: &f64) -> bool {
    *angle_deg == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Campaign> {
        Campaign::from_toml_str(text, Path::new("c.toml"))
    }

    const ONE: &str = "seed = 3\nrealizations = 2\n[[samples]]\nkind = \"crystalline\"\n\
                       radius_mm = 1.5\n";

    #[test]
    fn list_and_range_resolve() {
        let c = parse(&format!("{ONE}energies_j = [2, 1.5]\n")).unwrap();
        let s = &c.samples[0];
        assert_eq!(s.name, "crystalline-1.5mm");
        assert_eq!(s.energies_j, [1.5, 2.0]);
        assert_eq!(c.run_count(), 4);
        let c = parse(&format!(
            "{ONE}energies_j = {{ from = 40, to = 200, count = 9 }}\n"
        ))
        .unwrap();
        assert_eq!(
            c.samples[0].energies_j,
            [40.0, 60.0, 80.0, 100.0, 120.0, 140.0, 160.0, 180.0, 200.0]
        );
        let c = parse(&format!(
            "{ONE}energies_j = {{ from = 1, to = 100, count = 3, spacing = \"log\" }}\n"
        ))
        .unwrap();
        let e = &c.samples[0].energies_j;
        assert_eq!((e[0], e[2]), (1.0, 100.0));
        assert!((e[1] - 10.0).abs() < 1e-12);
    }

    #[test]
    fn an_oblique_sample_keeps_its_angle_and_head_on_ones_their_resolved_text() {
        let oblique = parse(&format!("{ONE}energies_j = [1]\nangle_deg = 30\n")).unwrap();
        assert_eq!(oblique.samples[0].angle_deg, 30.0);
        assert!(oblique.to_toml_string().contains("angle_deg = 30"));
        // Head-on (the default) writes no angle, so campaigns made before keep their
        // fingerprint.
        let head_on = parse(&format!("{ONE}energies_j = [1]\n")).unwrap();
        assert_eq!(head_on.samples[0].angle_deg, 0.0);
        assert!(!head_on.to_toml_string().contains("angle_deg"));
        let explicit = parse(&format!("{ONE}energies_j = [1]\nangle_deg = 0\n")).unwrap();
        assert_eq!(explicit.to_toml_string(), head_on.to_toml_string());
    }

    #[test]
    fn a_crushing_sample_has_one_energy_zero_and_impacts_keep_their_resolved_text() {
        let c = parse(&format!(
            "{ONE}test = \"crush\"\nspeed_m_s = 0.5\n[[samples]]\nname = \"b\"\n\
             kind = \"crystalline\"\nradius_mm = 1.5\nenergies_j = [1]\n"
        ))
        .unwrap();
        let crush = &c.samples[0];
        assert_eq!(crush.test(), Test::Crush);
        assert_eq!(crush.energies_j, [0.0]);
        let spec = crush.crush.unwrap();
        assert_eq!(spec.speed_m_s, 0.5);
        assert_eq!(spec.stop_force_fraction, DEFAULT_STOP_FORCE_FRACTION);
        assert_eq!(spec.max_displacement_mm, None);
        assert_eq!(c.run_count(), 2 + 2);
        assert_eq!(c.samples[1].test(), Test::Impact);
        let text = c.to_toml_string();
        assert!(text.contains("speed_m_s = 0.5"), "{text}");
        // An impact sample writes no crushing keys, so its campaign keeps its fingerprint.
        let impact = parse(&format!("{ONE}energies_j = [1]\n")).unwrap();
        assert!(!impact.to_toml_string().contains("crush"));
    }

    #[test]
    fn some_energies_may_have_more_realizations() {
        let c = parse(&format!(
            "{ONE}energies_j = [50, 58, 62.5]\nrealizations_at = {{ 58 = 6, \"62.5\" = 4 }}\n"
        ))
        .unwrap();
        let s = &c.samples[0];
        assert_eq!(s.realizations_at, [(58.0, 6), (62.5, 4)]);
        assert_eq!([50.0, 58.0, 62.5].map(|e| s.realizations_for(e)), [2, 6, 4]);
        assert_eq!(c.run_count(), 2 + 6 + 4);
        let plain = parse(&format!("{ONE}energies_j = [50, 58]\n")).unwrap();
        assert!(!plain.to_toml_string().contains("realizations_at"));
        for (extra, needle) in [
            ("realizations_at = { 59 = 6 }", "59 J is not one of"),
            ("realizations_at = { x = 6 }", "`x` is not an energy"),
            ("realizations_at = { 58 = 0 }", "58 = 0 is invalid"),
        ] {
            let err = parse(&format!("{ONE}energies_j = [50, 58]\n{extra}\n"))
                .unwrap_err()
                .to_string();
            assert!(err.contains(needle), "{extra}: {err}");
        }
    }

    #[test]
    fn problems_are_named() {
        for (text, needle) in [
            (format!("{ONE}energies_j = []\n"), "energies_j is empty"),
            (format!("{ONE}energies_j = [1, 1]\n"), "listed twice"),
            (format!("{ONE}energies_j = [-1]\n"), "energy -1 J"),
            (format!("{ONE}energy_j = [1]\n"), "energy_j"),
            (ONE.to_string(), "no `energies_j`"),
            (
                format!("{ONE}energies_j = {{ from = 1, to = 2 }}\n"),
                "`count`",
            ),
            (
                format!("{ONE}energies_j = [1]\nmax_time_us = 0\n"),
                "max_time_us",
            ),
            (
                format!("{ONE}energies_j = [1]\norientation = \"1,2\"\n"),
                "orientation",
            ),
            (
                format!("{ONE}energies_j = [1]\nangle_deg = 90\n"),
                "angle_deg = 90",
            ),
            (
                format!("{ONE}energies_j = [1]\nangle_deg = -5\n"),
                "angle_deg = -5",
            ),
            (
                format!("{ONE}energies_j = [1]\nname = \"a b\"\n"),
                "name 'a b'",
            ),
            (
                format!("{ONE}energies_j = [1]\nsample = \"x\"\n"),
                "both given",
            ),
            (
                "seed = 1\nrealizations = 1\n[[samples]]\nkind = \"cubic\"\n".into(),
                "cubic",
            ),
            ("seed = 1\nsamples = []\n".into(), "no [[samples]]"),
            ("realizations = 1\nsamples = []\n".into(), "seed"),
            ("seed = 1\n[[samples]\n".into(), "line 2"),
        ] {
            let err = parse(&text).unwrap_err().to_string();
            assert!(err.contains(needle), "{text}\n-> {err}");
            assert!(err.contains("c.toml"), "{err}");
        }
    }
}
