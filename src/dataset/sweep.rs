//! The sweep file: a base run config, fixed overrides, axes (grids and
//! seeded random draws) over config key paths, labels and split fractions
//! (`docs/datasets.md`), and the plan of runs it expands to.

use super::hash::{derive, u63, unit_interval};
use super::paths::{KeyPath, Root};
use super::split::{Method, Split, Unit};
use crate::config::{ConfigError, LoadedRun, PedestalState, RigConfig, RunConfig, Source};
use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use serde::Deserialize;
use std::fmt;
use std::path::{Path, PathBuf};

/// Most runs in one sweep (grid points x samples): the plan holds every
/// run, each built and validated up front (about 1 ms each), and run ids
/// have six digits of draw index.
pub const MAX_RUNS: usize = 100_000;

/// An error in a sweep file, naming the file, its line where known, and
/// the axis or key at fault.
#[derive(Debug)]
pub struct SweepError {
    /// The sweep file.
    pub file: PathBuf,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// What is wrong, starting with the axis or key (e.g. "axis `gap`: ...").
    pub message: String,
}

impl fmt::Display for SweepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for SweepError {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    sweep: SweepSection,
    #[serde(default)]
    set: toml::Table,
    #[serde(default, rename = "axis")]
    axes: Vec<AxisFile>,
    #[serde(default)]
    labels: LabelFile,
    #[serde(default)]
    split: Option<SplitFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepSection {
    #[serde(default)]
    name: Option<String>,
    base: String,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    samples: Option<i64>,
    /// One paragraph for the dataset card.
    #[serde(default)]
    description: Option<String>,
    /// The dataset's license (SPDX id or text) for the dataset card.
    #[serde(default)]
    license: Option<String>,
    /// How to cite the dataset, for the dataset card.
    #[serde(default)]
    citation: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    key: Option<String>,
    #[serde(default)]
    keys: Option<Vec<String>>,
    #[serde(default)]
    values: Option<Vec<toml::Value>>,
    #[serde(default)]
    from: Option<f64>,
    #[serde(default)]
    to: Option<f64>,
    #[serde(default)]
    steps: Option<i64>,
    #[serde(default)]
    spacing: Option<String>,
    #[serde(default)]
    draw: Option<String>,
    #[serde(default)]
    mean: Option<f64>,
    #[serde(default)]
    std: Option<f64>,
    #[serde(default)]
    min: Option<f64>,
    #[serde(default)]
    max: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct LabelFile {
    #[serde(default)]
    active: Option<String>,
    #[serde(default)]
    min_impacts: Option<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SplitFile {
    train: f64,
    validation: f64,
    test: f64,
    /// `stratified` (default), `grouped` or `hash`.
    method: Option<String>,
    /// Axis whose value keeps runs together (`grouped`).
    group: Option<String>,
    /// Equal-width bins of a drawn numeric group axis.
    bins: Option<i64>,
}

/// How an axis produces its values.
#[derive(Clone, Debug, PartialEq)]
pub enum AxisKind {
    /// Grid values, combined with the other grid axes as a Cartesian product.
    Grid(Vec<toml::Value>),
    /// Uniform draw in `[from, to)`.
    Uniform { from: f64, to: f64 },
    /// Log-uniform draw in `[from, to)`, `0 < from < to`.
    LogUniform { from: f64, to: f64 },
    /// Normal draw.
    Normal { mean: f64, std: f64 },
    /// One of the values, each equally likely.
    Choice(Vec<toml::Value>),
}

/// One axis of a sweep.
#[derive(Clone, Debug)]
pub struct Axis {
    /// Name (manifest column `param.NAME`); default the first key path.
    pub name: String,
    /// Key paths that all receive the axis value.
    pub keys: Vec<KeyPath>,
    /// Values or distribution.
    pub kind: AxisKind,
    /// Clamp of random draws (`min`, `max`).
    pub clamp: (Option<f64>, Option<f64>),
    line: Option<usize>,
}

impl Axis {
    /// Whether the axis is a grid axis.
    pub fn is_grid(&self) -> bool {
        matches!(self.kind, AxisKind::Grid(_))
    }

    /// Draws the value of a random axis for run `id`: its own ChaCha20
    /// stream seeded from (sweep seed, run id, axis name), so the value does
    /// not depend on other runs, other axes or the shard.
    fn draw(&self, seed: u64, id: &str) -> toml::Value {
        let mut rng = ChaCha20Rng::from_seed(derive(seed, id, &format!("axis:{}", self.name)));
        let mut u = || unit_interval(rng.next_u64());
        let x = match &self.kind {
            AxisKind::Grid(_) => return toml::Value::Boolean(false),
            AxisKind::Choice(v) => {
                let i = ((u() * v.len() as f64) as usize).min(v.len() - 1);
                return v[i].clone();
            }
            AxisKind::Uniform { from, to } => from + (to - from) * u(),
            AxisKind::LogUniform { from, to } => (from.ln() + (to.ln() - from.ln()) * u()).exp(),
            AxisKind::Normal { mean, std } => {
                // Box-Muller; 1 - u is in (0, 1].
                let (u1, u2) = (1.0 - u(), u());
                mean + std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            }
        };
        let x = match self.clamp {
            (Some(lo), _) if x < lo => lo,
            (_, Some(hi)) if x > hi => hi,
            _ => x,
        };
        toml::Value::Float(x)
    }
}

/// When a run's ground truth counts as "the pedestal was active".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActiveRule {
    /// An edge of the pedestal left contact after the run-in.
    LiftOff,
    /// At least `min_impacts` impacts after the run-in.
    Impacts,
    /// Either of the two (default).
    LiftOffOrImpacts,
}

/// How labels derive from the configured fault and the ground truth.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LabelRule {
    /// What counts as active.
    pub active: ActiveRule,
    /// Impacts needed for the impact criterion (default 1).
    pub min_impacts: u64,
}

impl LabelRule {
    /// Whether a run with these ground-truth numbers was active.
    pub fn is_active(&self, lifted_off: bool, impacts: u64) -> bool {
        let hit = impacts >= self.min_impacts;
        match self.active {
            ActiveRule::LiftOff => lifted_off,
            ActiveRule::Impacts => hit,
            ActiveRule::LiftOffOrImpacts => lifted_off || hit,
        }
    }

    /// The derived label: `loose_active`, `loose_inactive`, `normal` or
    /// `normal_lifting` (a tightened pedestal that still left contact).
    pub fn label(&self, loose: bool, lifted_off: bool, impacts: u64) -> &'static str {
        match (loose, self.is_active(lifted_off, impacts)) {
            (true, true) => "loose_active",
            (true, false) => "loose_inactive",
            (false, false) => "normal",
            (false, true) => "normal_lifting",
        }
    }

    /// [`LabelRule::label`] with the rub's truth: `rub_contacts` is `None`
    /// without a rub (the pedestal's label alone). With one, a run whose
    /// pedestal label is `normal` is `rub` when the rotor touched the
    /// casing after the run-in and `rub_inactive` when it never did (the
    /// rig moved exactly as without a rub); any other pedestal label gets
    /// `+rub` or `+rub_inactive` appended.
    pub fn label_with_rub(
        &self,
        loose: bool,
        lifted_off: bool,
        impacts: u64,
        rub_contacts: Option<u64>,
    ) -> String {
        let ped = self.label(loose, lifted_off, impacts);
        match (ped, rub_contacts) {
            (p, None) => p.to_string(),
            ("normal", Some(c)) if c > 0 => "rub".into(),
            ("normal", Some(_)) => "rub_inactive".into(),
            (p, Some(c)) if c > 0 => format!("{p}+rub"),
            (p, Some(_)) => format!("{p}+rub_inactive"),
        }
    }
}

/// The configured fault of a run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Configured {
    /// `loose` or `normal`.
    pub state: &'static str,
    /// `A` or `B` when loose, else empty.
    pub side: String,
    /// The fault's pedestal, or empty when the run has no `[fault]`.
    pub pedestal: String,
    /// The rubbing disk, or empty when the run has no (enabled) `[rub]`.
    pub rub: String,
}

impl Configured {
    fn of(run: &RunConfig) -> Self {
        let rub = run.active_rub().map(|r| r.disk.clone()).unwrap_or_default();
        let c = match &run.fault {
            Some(f) if f.state == PedestalState::Loose => Self {
                state: "loose",
                side: format!("{:?}", f.loose_side),
                pedestal: f.pedestal.clone(),
                rub: String::new(),
            },
            Some(f) => Self {
                state: "normal",
                side: String::new(),
                pedestal: f.pedestal.clone(),
                rub: String::new(),
            },
            None => Self {
                state: "normal",
                side: String::new(),
                pedestal: String::new(),
                rub: String::new(),
            },
        };
        Self { rub, ..c }
    }
}

/// One planned run.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    /// Stable id: 16 hex digits of sha256 over the run's config (run and
    /// rig TOML without the seed), its grid point and draw index. It says
    /// nothing about the class.
    pub id: String,
    /// Values of the axes that act on the run, in axis order: (axis name,
    /// value).
    pub params: Vec<(String, toml::Value)>,
    /// Axes that do not act on this run (the loosened side's parameters of
    /// a run whose pedestal is tight): not drawn, not set, null in the
    /// manifest.
    pub inactive: Vec<String>,
    /// Simulation (noise) seed, from (sweep seed, run id).
    pub seed: u64,
    /// sha256 of the exact run and rig TOML the run simulates.
    pub config_sha256: String,
    /// The configured fault.
    pub configured: Configured,
    /// Output duration, s.
    pub duration: f64,
    /// Run-in, s.
    pub run_in: f64,
    /// Grid point (the stratum of the split).
    pub grid_point: usize,
    /// `train`, `validation` or `test`.
    pub split: &'static str,
}

/// Fault keys that act only on the loosened side: an axis setting only
/// these does not act on a run whose pedestal is tight.
const LOOSE_ONLY: &[&str] = &[
    "fault.loose_side",
    "fault.gap",
    "fault.bolt_stiffness",
    "fault.cap_stiffness",
    "fault.preload",
    "fault.restitution",
];

/// The free text of the dataset card, from the sweep file's `[sweep]`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, Deserialize)]
pub struct CardText {
    /// `description`.
    #[serde(default)]
    pub description: String,
    /// `license`.
    #[serde(default)]
    pub license: String,
    /// `citation`.
    #[serde(default)]
    pub citation: String,
}

/// A parsed, checked sweep file.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The sweep file.
    pub file: PathBuf,
    /// Sweep name (default: the file stem); names the configs in the MCAPs.
    pub name: String,
    /// Sweep seed.
    pub seed: u64,
    /// Runs per grid point.
    pub samples: u64,
    /// The axes, in file order.
    pub axes: Vec<Axis>,
    /// Labels.
    pub labels: LabelRule,
    /// Train/validation/test fractions.
    pub split: Split,
    /// Dataset card text: description, license, citation (`[sweep]` keys).
    pub card: CardText,
    /// The base run, loaded and validated.
    pub base: LoadedRun,
    run_tree: toml::Value,
    rig_tree: toml::Value,
    rig_name: String,
    text: String,
}

/// Line of the `k`-th `[[axis]]` table, or of a top-level key.
fn line_of_axis(text: &str, k: usize) -> Option<usize> {
    use toml::de::{DeTable, DeValue};
    let doc = DeTable::parse(text).ok()?;
    let (_, v) = doc.get_ref().iter().find(|(n, _)| n.get_ref() == "axis")?;
    match v.get_ref() {
        DeValue::Array(a) => a.get(k).map(|i| line_at(text, i.span().start)),
        _ => None,
    }
}

fn line_of_key(text: &str, section: &str, key: &str) -> Option<usize> {
    use toml::de::{DeTable, DeValue};
    let doc = DeTable::parse(text).ok()?;
    let (_, v) = doc.get_ref().iter().find(|(n, _)| n.get_ref() == section)?;
    let DeValue::Table(t) = v.get_ref() else {
        return Some(line_at(text, v.span().start));
    };
    t.iter()
        .find(|(n, _)| n.get_ref() == key)
        .map(|(n, _)| line_at(text, n.span().start))
        .or_else(|| Some(line_at(text, v.span().start)))
}

fn line_at(text: &str, pos: usize) -> usize {
    text.as_bytes()[..pos.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Text of a value for ids, CSV cells and messages: strings bare, numbers in
/// their shortest round-trip form, anything else as inline TOML.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(x) => format!("{x:?}"),
        toml::Value::Boolean(b) => b.to_string(),
        other => other.to_string(),
    }
}

impl Sweep {
    /// Reads and checks a sweep file: the schema, every axis (each value of
    /// each grid axis and the range of each random axis, applied alone to the
    /// base and validated like a hand-written config), labels and split.
    /// `<embedded>/sweeps/NAME` loads an embedded sweep (its base then
    /// among the embedded run configs).
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let text = Source::read(path)
            .map_err(|e| SweepError {
                file: path.to_path_buf(),
                line: None,
                message: match e {
                    ConfigError::Io { source, .. } => format!("cannot read: {source}"),
                    other => other.to_string(),
                },
            })?
            .text;
        Self::from_text(path, &text)
    }

    /// As [`Sweep::load`], with the text already in memory (`path` locates
    /// the base config and names the file in errors).
    pub fn from_text(path: &Path, text: &str) -> Result<Self, SweepError> {
        let err = |line: Option<usize>, message: String| SweepError {
            file: path.to_path_buf(),
            line,
            message,
        };
        let f: SweepFile = toml::from_str(text).map_err(|e| {
            err(
                e.span().map(|s| line_at(text, s.start)),
                e.message().trim_end().to_string(),
            )
        })?;
        let samples = match f.sweep.samples {
            None => 1,
            Some(n) if n >= 1 => n as u64,
            Some(n) => {
                return Err(err(
                    line_of_key(text, "sweep", "samples"),
                    format!("key `sweep.samples`: {n} runs per grid point; expected a count >= 1"),
                ));
            }
        };
        let name = match f.sweep.name {
            Some(n) if !n.trim().is_empty() && !n.contains(['/', '\\']) => n,
            Some(n) => {
                return Err(err(
                    line_of_key(text, "sweep", "name"),
                    format!("key `sweep.name`: `{n}` is not a name (non-empty, no `/`)"),
                ));
            }
            None => path
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_else(|| "sweep".into()),
        };
        // `base = "<embedded>/NAME"` names an embedded run from anywhere.
        let base_path = if crate::config::embedded::is_embedded_path(Path::new(&f.sweep.base)) {
            PathBuf::from(&f.sweep.base)
        } else {
            path.parent().unwrap_or(Path::new(".")).join(&f.sweep.base)
        };
        let base = LoadedRun::from_file(&base_path).map_err(|e| {
            err(
                line_of_key(text, "sweep", "base"),
                format!("key `sweep.base`: the base run config does not load: {e}"),
            )
        })?;
        let mut run_tree = toml::Value::try_from(&base.run)
            .map_err(|e| err(None, format!("base run config: cannot re-serialise: {e}")))?;
        let mut rig_tree = toml::Value::try_from(&base.rig)
            .map_err(|e| err(None, format!("base rig config: cannot re-serialise: {e}")))?;
        let rig_name = base
            .rig_source
            .path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| "rig.toml".into());

        // Fixed overrides.
        let mut set_keys: Vec<(String, KeyPath)> = Vec::new();
        for (k, v) in &f.set {
            let line = line_of_key(text, "set", k);
            let p = KeyPath::parse(k).map_err(|e| err(line, format!("key `set.\"{k}\"`: {e}")))?;
            check_reserved(&p).map_err(|e| err(line, format!("key `set.\"{k}\"`: {e}")))?;
            let tree = match p.root {
                Root::Run => &mut run_tree,
                Root::Rig => &mut rig_tree,
            };
            p.set(tree, v.clone())
                .map_err(|e| err(line, format!("key `set.\"{k}\"`: {e}")))?;
            set_keys.push((format!("set.\"{k}\""), p));
        }

        // Labels and split.
        let active = match f.labels.active.as_deref() {
            None | Some("lift_off_or_impacts") => ActiveRule::LiftOffOrImpacts,
            Some("lift_off") => ActiveRule::LiftOff,
            Some("impacts") => ActiveRule::Impacts,
            Some(o) => {
                return Err(err(
                    line_of_key(text, "labels", "active"),
                    format!(
                        "key `labels.active`: `{o}`; expected `lift_off`, `impacts` or `lift_off_or_impacts`"
                    ),
                ));
            }
        };
        let min_impacts = match f.labels.min_impacts {
            None => 1,
            Some(n) if n >= 1 => n as u64,
            Some(n) => {
                return Err(err(
                    line_of_key(text, "labels", "min_impacts"),
                    format!("key `labels.min_impacts`: {n}; expected a count >= 1"),
                ));
            }
        };
        let split = match &f.split {
            None => Split::default(),
            Some(s) => {
                let mut sp = Split::new(s.train, s.validation, s.test).map_err(|e| {
                    err(
                        line_of_key(text, "split", "train"),
                        format!("`[split]`: {e}"),
                    )
                })?;
                let bad = |key: &str, m: String| err(line_of_key(text, "split", key), m);
                sp.method = match (s.method.as_deref(), &s.group) {
                    (None | Some("stratified"), None) => Method::Stratified,
                    (Some("hash"), None) => Method::Hash,
                    (None | Some("grouped"), Some(g)) => {
                        let bins = match s.bins {
                            None => 0,
                            Some(b) if b >= 1 => b as usize,
                            Some(b) => {
                                return Err(bad(
                                    "bins",
                                    format!("key `split.bins`: {b}; expected a count >= 1"),
                                ));
                            }
                        };
                        Method::Grouped {
                            axis: g.clone(),
                            bins,
                        }
                    }
                    (Some("grouped"), None) => {
                        return Err(bad(
                            "method",
                            "key `split.method` = \"grouped\" needs `group = \"AXIS\"` (the axis whose value keeps runs together)".into(),
                        ));
                    }
                    (Some(m @ ("stratified" | "hash")), Some(_)) => {
                        return Err(bad(
                            "group",
                            format!(
                                "key `split.group` applies to `method = \"grouped\"`, not `{m}`"
                            ),
                        ));
                    }
                    (Some(o), _) => {
                        return Err(bad(
                            "method",
                            format!(
                                "key `split.method`: `{o}`; expected `stratified` (exact counts per grid point), `grouped` or `hash`"
                            ),
                        ));
                    }
                };
                if s.bins.is_some() && !matches!(sp.method, Method::Grouped { .. }) {
                    return Err(bad(
                        "bins",
                        "key `split.bins` applies to `method = \"grouped\"`".into(),
                    ));
                }
                sp
            }
        };

        let mut sweep = Self {
            file: path.to_path_buf(),
            name,
            seed: f.sweep.seed,
            samples,
            axes: Vec::new(),
            labels: LabelRule {
                active,
                min_impacts,
            },
            split,
            card: CardText {
                description: f.sweep.description.clone().unwrap_or_default(),
                license: f.sweep.license.clone().unwrap_or_default(),
                citation: f.sweep.citation.clone().unwrap_or_default(),
            },
            base,
            run_tree,
            rig_tree,
            rig_name,
            text: text.to_string(),
        };
        // Check the fixed overrides alone.
        sweep
            .build(&[], 0, "base")
            .map_err(|e| err(line_of_key(text, "set", ""), format!("`[set]`: {e}")))?;

        // Axes.
        for (k, a) in f.axes.iter().enumerate() {
            let line = line_of_axis(text, k);
            let mut axis = parse_axis(a, k).map_err(|e| err(line, e))?;
            axis.line = line;
            if sweep.axes.iter().any(|b| b.name == axis.name) {
                return Err(err(
                    line,
                    format!("axis `{}`: a second axis of that name", axis.name),
                ));
            }
            for p in &axis.keys {
                for b in &sweep.axes {
                    if let Some(q) = b.keys.iter().find(|q| q.overlaps(p)) {
                        return Err(err(
                            line,
                            format!(
                                "axis `{}`: key path `{p}` overlaps `{q}` of axis `{}`",
                                axis.name, b.name
                            ),
                        ));
                    }
                }
                if let Some((w, q)) = set_keys.iter().find(|(_, q)| q.overlaps(p)) {
                    return Err(err(
                        line,
                        format!("axis `{}`: key path `{p}` overlaps `{q}` of {w}", axis.name),
                    ));
                }
            }
            sweep.axes.push(axis);
            sweep.check_size(text)?;
            let axis = sweep.axes.last().cloned();
            if let Some(axis) = axis {
                sweep.check_axis_alone(&axis).map_err(|e| err(line, e))?;
            }
        }
        sweep.check_size(text)?;
        if let Method::Grouped { axis, bins } = &sweep.split.method {
            let line = line_of_key(text, "split", "group");
            let Some(a) = sweep.axes.iter().find(|a| &a.name == axis) else {
                let names: Vec<&str> = sweep.axes.iter().map(|a| a.name.as_str()).collect();
                return Err(err(
                    line,
                    format!(
                        "key `split.group`: no axis `{axis}`; expected one of: {}",
                        names.join(", ")
                    ),
                ));
            };
            let numeric = matches!(
                a.kind,
                AxisKind::Uniform { .. } | AxisKind::LogUniform { .. } | AxisKind::Normal { .. }
            );
            if numeric && *bins == 0 {
                return Err(err(
                    line,
                    format!(
                        "key `split.group`: axis `{axis}` is drawn, so every run has a value of its own; \
                         give `bins = N` (equal-width bins over its range)"
                    ),
                ));
            }
            if !numeric && *bins > 0 {
                return Err(err(
                    line_of_key(text, "split", "bins"),
                    format!(
                        "key `split.bins`: axis `{axis}` takes listed values; bins apply to a drawn numeric axis"
                    ),
                ));
            }
        }
        Ok(sweep)
    }

    /// Refuses more than [`MAX_RUNS`] runs (grid points x samples), before
    /// anything is planned or allocated.
    fn check_size(&self, text: &str) -> Result<(), SweepError> {
        let points = self
            .axes
            .iter()
            .map(|a| match &a.kind {
                AxisKind::Grid(v) => v.len() as u128,
                _ => 1,
            })
            .fold(1u128, |p, n| p.saturating_mul(n));
        let runs = points.saturating_mul(self.samples as u128);
        if runs <= MAX_RUNS as u128 {
            return Ok(());
        }
        let (key, what) = if self.samples > 1 {
            ("samples", "key `sweep.samples`")
        } else {
            ("", "the grid axes")
        };
        Err(SweepError {
            file: self.file.clone(),
            line: line_of_key(text, "sweep", key),
            message: format!(
                "{what}: {} runs per grid point x {points} grid points = {runs} runs; \
                 expected at most {MAX_RUNS} runs per sweep (every run is planned, validated and \
                 listed before the first starts; split a larger dataset into several sweeps)",
                self.samples
            ),
        })
    }

    /// Applies one axis alone to the base: every grid or choice value, the
    /// ends of a uniform range, mean +- 3 std of a normal (clamped).
    fn check_axis_alone(&self, axis: &Axis) -> Result<(), String> {
        let vals: Vec<toml::Value> = match &axis.kind {
            AxisKind::Grid(v) | AxisKind::Choice(v) => v.clone(),
            AxisKind::Uniform { from, to } | AxisKind::LogUniform { from, to } => {
                vec![toml::Value::Float(*from), toml::Value::Float(*to)]
            }
            AxisKind::Normal { mean, std } => {
                let c = |x: f64| {
                    let x = axis.clamp.0.map_or(x, |lo| x.max(lo));
                    toml::Value::Float(axis.clamp.1.map_or(x, |hi| x.min(hi)))
                };
                vec![c(mean - 3.0 * std), c(*mean), c(mean + 3.0 * std)]
            }
        };
        for v in vals {
            let p = [(axis.name.clone(), v.clone())];
            self.build_with(&[axis], &p, 0, "check")
                .map_err(|e| format!("axis `{}` = {}: {e}", axis.name, value_text(&v)))?;
        }
        Ok(())
    }

    /// Number of grid points (product of the grid axes' sizes).
    pub fn grid_points(&self) -> usize {
        self.axes
            .iter()
            .map(|a| match &a.kind {
                AxisKind::Grid(v) => v.len(),
                _ => 1,
            })
            .product()
    }

    /// Total number of runs.
    pub fn run_count(&self) -> usize {
        self.grid_points() * self.samples as usize
    }

    /// Every run of the sweep, in plan order (grid point, then draw index),
    /// each built and validated. The first run that does not validate stops
    /// the plan with an error naming the run, its axis values and, when one
    /// axis alone is at fault, that axis.
    pub fn plan(&self) -> Result<Vec<PlannedRun>, SweepError> {
        let grid: Vec<&Axis> = self.axes.iter().filter(|a| a.is_grid()).collect();
        let sizes: Vec<usize> = grid
            .iter()
            .map(|a| match &a.kind {
                AxisKind::Grid(v) => v.len(),
                _ => 1,
            })
            .collect();
        let points: usize = sizes.iter().product();
        // (grid point, draw index, grid values, canonical grid text)
        type Draft = (usize, u64, Vec<(String, toml::Value)>, String);
        let mut drafts: Vec<Draft> = Vec::with_capacity(points * self.samples as usize);
        for p in 0..points {
            // Mixed-radix index, last axis fastest.
            let mut idx = vec![0; grid.len()];
            let mut r = p;
            for k in (0..grid.len()).rev() {
                idx[k] = r % sizes[k];
                r /= sizes[k];
            }
            let mut point: Vec<(String, toml::Value)> = Vec::new();
            for (k, a) in grid.iter().enumerate() {
                if let AxisKind::Grid(v) = &a.kind {
                    point.push((a.name.clone(), v[idx[k]].clone()));
                }
            }
            let mut canon: Vec<String> = point
                .iter()
                .map(|(n, v)| format!("{n}={}", value_text(v)))
                .collect();
            canon.sort();
            for k in 0..self.samples {
                drafts.push((p, k, point.clone(), canon.join("\n")));
            }
        }
        // Draw, derive the id, build and validate every run, in parallel
        // (about 1 ms each).
        let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
        let built = super::runner::par_map(&drafts, jobs, |(p, k, point, canon)| {
            self.draft_run(*p, *k, point, canon)
        });
        let mut out = Vec::with_capacity(built.len());
        let mut seen: std::collections::HashMap<String, usize> = Default::default();
        for r in built {
            let run = match r {
                Ok(run) => run,
                Err((id, params, seed, e)) => return Err(self.plan_error(&id, &params, seed, e)),
            };
            if let Some(q) = seen.insert(run.id.clone(), out.len()) {
                return Err(SweepError {
                    file: self.file.clone(),
                    line: None,
                    message: format!(
                        "runs {q} and {} of the plan have the same id {}; this should not happen, please report it",
                        out.len(),
                        run.id
                    ),
                });
            }
            out.push(run);
        }
        let groups: Vec<String> = out.iter().map(|r| self.group_key(r)).collect();
        let units: Vec<Unit<'_>> = out
            .iter()
            .zip(groups)
            .map(|(r, group)| Unit {
                id: &r.id,
                stratum: r.grid_point,
                group,
            })
            .collect();
        let splits = self.split.assign_all(self.seed, &units);
        for (r, s) in out.iter_mut().zip(splits) {
            r.split = s;
        }
        Ok(out)
    }

    /// One run of the plan: the axis draws (keyed by grid point and draw
    /// index), the axes that do not act on it, its id and seed, and the
    /// validated config. On failure: (id, values, seed, error).
    #[allow(clippy::type_complexity)]
    fn draft_run(
        &self,
        p: usize,
        k: u64,
        point: &[(String, toml::Value)],
        canon: &str,
    ) -> Result<PlannedRun, (String, Vec<(String, toml::Value)>, u64, String)> {
        let key = format!("{canon}\n#{k}");
        let all: Vec<(String, toml::Value)> = self
            .axes
            .iter()
            .map(|a| {
                let v = match &a.kind {
                    AxisKind::Grid(_) => point
                        .iter()
                        .find(|(n, _)| n == &a.name)
                        .map(|(_, v)| v.clone())
                        .unwrap_or(toml::Value::Boolean(false)),
                    _ => a.draw(self.seed, &key),
                };
                (a.name.clone(), v)
            })
            .collect();
        let fail =
            |params: &[(String, toml::Value)], e: String| (key.clone(), params.to_vec(), 0, e);
        let axes: Vec<&Axis> = self.axes.iter().collect();
        let (run_tree, _) = self.trees(&axes, &all).map_err(|e| fail(&all, e))?;
        let loose = run_tree
            .get("fault")
            .and_then(|f| f.get("state"))
            .and_then(|s| s.as_str())
            == Some("loose");
        // `[rub]` keys but `enabled` act only when the rub is enabled (a
        // present section without `enabled` is enabled)
        let rub_on = run_tree
            .get("rub")
            .is_some_and(|r| r.get("enabled").and_then(|e| e.as_bool()).unwrap_or(true));
        let rub_only = |k: &str| k.starts_with("rub.") && k != "rub.enabled";
        let acts = |a: &Axis| {
            let keys = || a.keys.iter().filter(|p| p.root == Root::Run);
            let all_run = a.keys.iter().all(|p| p.root == Root::Run);
            let loose_only =
                all_run && keys().all(|p| LOOSE_ONLY.contains(&p.config_key().as_str()));
            let rub_side = all_run && keys().all(|p| rub_only(&p.config_key()));
            (!loose_only || loose) && (!rub_side || rub_on)
        };
        let inactive: Vec<String> = self
            .axes
            .iter()
            .filter(|a| !acts(a))
            .map(|a| a.name.clone())
            .collect();
        let params: Vec<(String, toml::Value)> = all
            .into_iter()
            .filter(|(n, _)| !inactive.contains(n))
            .collect();
        let (run_tree, rig_tree) = self.trees(&axes, &params).map_err(|e| fail(&params, e))?;
        let mut h = toml::to_string(&run_tree)
            .map_err(|e| fail(&params, e.to_string()))?
            .into_bytes();
        h.push(0);
        h.extend(
            toml::to_string(&rig_tree)
                .map_err(|e| fail(&params, e.to_string()))?
                .bytes(),
        );
        h.extend(format!("\0{key}").bytes());
        let id = super::hash::sha256_hex(&h)[..16].to_string();
        let seed = u63(derive(self.seed, &id, "simulation"));
        let loaded = self
            .build(&params, seed, &id)
            .map_err(|e| (id.clone(), params.clone(), seed, e))?;
        Ok(PlannedRun {
            config_sha256: config_sha256(&loaded),
            configured: Configured::of(&loaded.run),
            duration: loaded.run.solver.duration,
            run_in: loaded.run.solver.run_in,
            id,
            params,
            inactive,
            seed,
            grid_point: p,
            split: "train",
        })
    }

    /// The error of a run that does not validate, naming the axis at fault
    /// when one alone is.
    fn plan_error(
        &self,
        id: &str,
        params: &[(String, toml::Value)],
        seed: u64,
        e: String,
    ) -> SweepError {
        let culprit = self.axes.iter().find(|a| {
            params.iter().any(|(n, v)| {
                n == &a.name
                    && self
                        .build_with(&[*a], &[(n.clone(), v.clone())], seed, id)
                        .is_err()
            })
        });
        let list: Vec<String> = params
            .iter()
            .map(|(n, v)| format!("{n} = {}", value_text(v)))
            .collect();
        let (line, who) = match culprit {
            Some(a) => (a.line, format!("axis `{}`", a.name)),
            None => (None, "the combination of axis values".to_string()),
        };
        let id = id.replace('\n', " ");
        SweepError {
            file: self.file.clone(),
            line,
            message: format!(
                "run {id} ({}): {who} makes the config invalid: {e}",
                list.join(", ")
            ),
        }
    }

    /// The group of a run for `grouped` splits (empty for other methods):
    /// the axis value, or its bin `bin K/N` for a drawn numeric axis;
    /// `inactive` where the axis does not act on the run.
    fn group_key(&self, r: &PlannedRun) -> String {
        let Method::Grouped { axis, bins } = &self.split.method else {
            return String::new();
        };
        let Some((_, v)) = r.params.iter().find(|(n, _)| n == axis) else {
            return "inactive".into();
        };
        if *bins == 0 {
            return value_text(v);
        }
        let Some(a) = self.axes.iter().find(|a| &a.name == axis) else {
            return value_text(v);
        };
        let x = v.as_float().unwrap_or(f64::NAN);
        let (lo, hi, x) = match a.kind {
            AxisKind::Uniform { from, to } => (from, to, x),
            AxisKind::LogUniform { from, to } => (from.ln(), to.ln(), x.ln()),
            AxisKind::Normal { mean, std } => (
                a.clamp.0.unwrap_or(mean - 3.0 * std),
                a.clamp.1.unwrap_or(mean + 3.0 * std),
                x,
            ),
            _ => return value_text(v),
        };
        let b = (((x - lo) / (hi - lo)) * *bins as f64).floor();
        let b = if b.is_finite() {
            (b.max(0.0) as usize).min(bins - 1)
        } else {
            0
        };
        format!("bin {}/{bins}", b + 1)
    }

    /// The validated config of a planned run.
    pub fn load_run(&self, run: &PlannedRun) -> Result<LoadedRun, String> {
        self.build(&run.params, run.seed, &run.id)
    }

    fn build(
        &self,
        params: &[(String, toml::Value)],
        seed: u64,
        id: &str,
    ) -> Result<LoadedRun, String> {
        let axes: Vec<&Axis> = self.axes.iter().collect();
        self.build_with(&axes, params, seed, id)
    }

    /// The base run and rig trees with `params` (matched to `axes` by name)
    /// applied.
    fn trees(
        &self,
        axes: &[&Axis],
        params: &[(String, toml::Value)],
    ) -> Result<(toml::Value, toml::Value), String> {
        let mut run_tree = self.run_tree.clone();
        let mut rig_tree = self.rig_tree.clone();
        for (name, v) in params {
            let Some(a) = axes.iter().find(|a| &a.name == name) else {
                continue;
            };
            for p in &a.keys {
                let tree = match p.root {
                    Root::Run => &mut run_tree,
                    Root::Rig => &mut rig_tree,
                };
                p.set(tree, v.clone())
                    .map_err(|e| format!("axis `{}`, key path `{p}`: {e}", a.name))?;
            }
        }
        Ok((run_tree, rig_tree))
    }

    /// Applies `params` (matched to `axes` by name) to the base trees, sets
    /// the seed, and parses and validates the result exactly like a config
    /// file.
    fn build_with(
        &self,
        axes: &[&Axis],
        params: &[(String, toml::Value)],
        seed: u64,
        id: &str,
    ) -> Result<LoadedRun, String> {
        let (mut run_tree, rig_tree) = self.trees(axes, params)?;
        if let toml::Value::Table(t) = &mut run_tree {
            t.insert("seed".into(), toml::Value::Integer(seed as i64));
            t.insert("rig".into(), toml::Value::String(self.rig_name.clone()));
        }
        let run_text = toml::to_string(&run_tree).map_err(|e| e.to_string())?;
        let rig_text = toml::to_string(&rig_tree).map_err(|e| e.to_string())?;
        let run_source = Source {
            path: PathBuf::from(format!("{}/{id}.toml", self.name)),
            text: run_text,
            overrides: Vec::new(),
        };
        let rig_source = Source {
            path: PathBuf::from(format!("{}/{}", self.name, self.rig_name)),
            text: rig_text,
            overrides: Vec::new(),
        };
        let parse_err = |src: &Source, e: toml::de::Error| {
            let line = e
                .span()
                .map(|s| format!(":{}", line_at(&src.text, s.start)))
                .unwrap_or_default();
            format!("{}{line}: {}", src.path.display(), e.message().trim_end())
        };
        let run: RunConfig =
            toml::from_str(&run_source.text).map_err(|e| parse_err(&run_source, e))?;
        let rig: RigConfig =
            toml::from_str(&rig_source.text).map_err(|e| parse_err(&rig_source, e))?;
        let loaded = LoadedRun {
            run,
            rig,
            run_source,
            rig_source,
        };
        loaded.revalidate().map_err(|e| e.to_string())?;
        check_acquisition(&loaded)?;
        Ok(loaded)
    }

    /// The sweep file text, as read.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// One line per axis for the dataset card: how its values are made.
    pub fn axis_descriptions(&self) -> Vec<(String, String, String)> {
        self.axes
            .iter()
            .map(|a| {
                let keys: Vec<String> = a.keys.iter().map(|k| format!("`{k}`")).collect();
                let vals =
                    |v: &[toml::Value]| v.iter().map(value_text).collect::<Vec<_>>().join(", ");
                let clamp = match a.clamp {
                    (None, None) => String::new(),
                    (lo, hi) => format!(
                        ", clamped to [{}, {}]",
                        lo.map_or("-inf".into(), |x| x.to_string()),
                        hi.map_or("inf".into(), |x| x.to_string())
                    ),
                };
                let how = match &a.kind {
                    AxisKind::Grid(v) => format!("grid: {}", vals(v)),
                    AxisKind::Choice(v) => format!("drawn uniformly from: {}", vals(v)),
                    AxisKind::Uniform { from, to } => format!("uniform in [{from}, {to}){clamp}"),
                    AxisKind::LogUniform { from, to } => {
                        format!("log-uniform in [{from}, {to}){clamp}")
                    }
                    AxisKind::Normal { mean, std } => {
                        format!("normal, mean {mean}, std {std}{clamp}")
                    }
                };
                (a.name.clone(), keys.join(", "), how)
            })
            .collect()
    }

    /// sha256 of the sweep file text.
    pub fn text_sha256(&self) -> String {
        super::hash::sha256_hex(self.text.as_bytes())
    }
}

/// sha256 of a run's config texts (run then rig).
pub fn config_sha256(loaded: &LoadedRun) -> String {
    let mut b = loaded.run_source.text.clone().into_bytes();
    b.push(0);
    b.extend_from_slice(loaded.rig_source.text.as_bytes());
    super::hash::sha256_hex(&b)
}

/// The checks `simulate` makes before stepping: the model builds and the
/// acquisition setup fits it and the solver step (e.g. a sample rate above
/// 1 / (4 dt)).
fn check_acquisition(loaded: &LoadedRun) -> Result<(), String> {
    let model = crate::model::Model::build(&loaded.rig, loaded.run.fault.as_ref())
        .map_err(|e| e.to_string())?;
    let speeds = crate::solver::SpeedProfile::from_run(&loaded.run, &model);
    crate::daq::Acquisition::new(
        &loaded.run.daq,
        &model,
        &speeds,
        loaded.run.solver.dt,
        loaded.run.seed,
    )
    .map(|_| ())
    .map_err(|e| {
        let crate::daq::DaqError::Invalid { key, .. } = &e;
        format!("{}: {e}", loaded.run_source.locate(key))
    })
}

fn check_reserved(p: &KeyPath) -> Result<(), String> {
    let k = p.config_key();
    if p.root == Root::Run && (k == "seed" || k == "rig") {
        return Err(format!(
            "`{p}` is set by the sweep (the seed from the sweep seed and run id, the rig from the base config)"
        ));
    }
    Ok(())
}

fn parse_axis(a: &AxisFile, k: usize) -> Result<Axis, String> {
    let mut key_texts: Vec<String> = Vec::new();
    if let Some(x) = &a.key {
        key_texts.push(x.clone());
    }
    if let Some(v) = &a.keys {
        key_texts.extend(v.iter().cloned());
    }
    let name = a
        .name
        .clone()
        .or_else(|| key_texts.first().cloned())
        .unwrap_or_else(|| format!("#{}", k + 1));
    let e = |m: String| format!("axis `{name}`: {m}");
    if key_texts.is_empty() {
        return Err(e(
            "no `key` (or `keys`): which config value does it set?".into()
        ));
    }
    if name.is_empty() || name.contains([',', '"', '\n']) {
        return Err(e(
            "the name must be non-empty, without `,` `\"` or newlines".into(),
        ));
    }
    let mut keys = Vec::new();
    for t in &key_texts {
        let p = KeyPath::parse(t).map_err(&e)?;
        check_reserved(&p).map_err(&e)?;
        keys.push(p);
    }
    let num = |x: Option<f64>, what: &str| -> Result<f64, String> {
        match x {
            Some(v) if v.is_finite() => Ok(v),
            Some(v) => Err(e(format!("`{what}` = {v} is not a finite number"))),
            None => Err(e(format!("`{what}` is missing"))),
        }
    };
    let kind = match a.draw.as_deref() {
        None => {
            if let Some(v) = &a.values {
                if a.from.is_some() || a.to.is_some() || a.steps.is_some() {
                    return Err(e("give `values` or `from`/`to`/`steps`, not both".into()));
                }
                if v.is_empty() {
                    return Err(e(
                        "`values` is empty: an axis needs at least one value".into()
                    ));
                }
                AxisKind::Grid(v.clone())
            } else {
                let (from, to) = (num(a.from, "from")?, num(a.to, "to")?);
                let steps = match a.steps {
                    Some(s) if s > MAX_RUNS as i64 => {
                        return Err(e(format!(
                            "`steps` = {s}; expected at most {MAX_RUNS} (the most runs a sweep may have)"
                        )));
                    }
                    Some(s) if s >= 1 => s as usize,
                    Some(s) => {
                        return Err(e(format!("`steps` = {s}; expected a count >= 1")));
                    }
                    None => {
                        return Err(e("`steps` is missing (or give `values`, or `draw`)".into()));
                    }
                };
                if steps >= 2 && from == to {
                    return Err(e(format!(
                        "empty range: `from` = `to` = {from} with {steps} steps"
                    )));
                }
                let log = match a.spacing.as_deref() {
                    None | Some("linear") => false,
                    Some("log") => true,
                    Some(o) => {
                        return Err(e(format!("`spacing` = `{o}`; expected `linear` or `log`")));
                    }
                };
                if log && !(from > 0.0 && to > 0.0) {
                    return Err(e("log spacing needs `from` and `to` > 0".into()));
                }
                let vals = (0..steps)
                    .map(|i| {
                        let t = if steps == 1 {
                            0.0
                        } else {
                            i as f64 / (steps - 1) as f64
                        };
                        let x = if i + 1 == steps && steps > 1 {
                            to
                        } else if log {
                            (from.ln() + (to.ln() - from.ln()) * t).exp()
                        } else {
                            from + (to - from) * t
                        };
                        toml::Value::Float(x)
                    })
                    .collect();
                AxisKind::Grid(vals)
            }
        }
        Some(d) => {
            if a.steps.is_some() || a.spacing.is_some() {
                return Err(e(
                    "`steps` and `spacing` are for grid axes, not `draw`".into()
                ));
            }
            match d {
                "uniform" | "log_uniform" => {
                    let (from, to) = (num(a.from, "from")?, num(a.to, "to")?);
                    if !(to > from) {
                        return Err(e(format!(
                            "empty range: `from` = {from}, `to` = {to}; expected from < to"
                        )));
                    }
                    if d == "uniform" {
                        AxisKind::Uniform { from, to }
                    } else {
                        if !(from > 0.0) {
                            return Err(e(format!("log_uniform needs `from` > 0, got {from}")));
                        }
                        AxisKind::LogUniform { from, to }
                    }
                }
                "normal" => {
                    let (mean, std) = (num(a.mean, "mean")?, num(a.std, "std")?);
                    if !(std > 0.0) {
                        return Err(e(format!("`std` = {std}; expected > 0")));
                    }
                    AxisKind::Normal { mean, std }
                }
                "choice" => match &a.values {
                    Some(v) if !v.is_empty() => AxisKind::Choice(v.clone()),
                    _ => return Err(e("`draw = \"choice\"` needs a non-empty `values`".into())),
                },
                o => {
                    return Err(e(format!(
                        "`draw` = `{o}`; expected `uniform`, `log_uniform`, `normal` or `choice`"
                    )));
                }
            }
        }
    };
    let random_num = matches!(
        kind,
        AxisKind::Uniform { .. } | AxisKind::LogUniform { .. } | AxisKind::Normal { .. }
    );
    if (a.min.is_some() || a.max.is_some()) && !random_num {
        return Err(e(
            "`min`/`max` clamp uniform, log_uniform and normal draws only".into(),
        ));
    }
    if let (Some(lo), Some(hi)) = (a.min, a.max)
        && !(hi >= lo)
    {
        return Err(e(format!("empty range: `min` = {lo} > `max` = {hi}")));
    }
    let extra = |set: bool, what: &str| -> Result<(), String> {
        if set {
            Err(e(format!("`{what}` does not apply to this axis kind")))
        } else {
            Ok(())
        }
    };
    match &kind {
        AxisKind::Grid(_) | AxisKind::Choice(_) => {
            extra(a.mean.is_some(), "mean")?;
            extra(a.std.is_some(), "std")?;
        }
        AxisKind::Uniform { .. } | AxisKind::LogUniform { .. } => {
            extra(a.values.is_some(), "values")?;
            extra(a.mean.is_some(), "mean")?;
            extra(a.std.is_some(), "std")?;
        }
        AxisKind::Normal { .. } => {
            extra(a.values.is_some(), "values")?;
            extra(a.from.is_some(), "from")?;
            extra(a.to.is_some(), "to")?;
        }
    }
    if matches!(kind, AxisKind::Choice(_)) {
        extra(a.from.is_some(), "from")?;
        extra(a.to.is_some(), "to")?;
    }
    Ok(Axis {
        name,
        keys,
        kind,
        clamp: (a.min, a.max),
        line: None,
    })
}
