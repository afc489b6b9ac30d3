//! Fault rules of `rotordaq analyze`, one file per family: [`looseness`],
//! [`unbalance`], [`misalignment`], [`rub`] (shaft orders, waveform and
//! orbit shape, per measuring location and shaft) and [`bearing`]
//! (envelope spectrum). Every threshold comes from [`DiagnosisConfig`] (the
//! default is `configs/diagnosis.toml`, embedded); the rules, their sources
//! and measured margins are in `docs/diagnosis.md`.
//!
//! Quantities are named in every evidence row: a ratio is either
//! *displacement-equivalent* (order `n` of an accelerometer divided by
//! `n^2`, of a velocity pickup by `n`) or *velocity* (the quantity of
//! ISO 20816 for casings: order `n` of a displacement probe times `n`, of an
//! accelerometer divided by `n`); a line's strength is in dB over its local
//! floor, which needs no unit.

use serde::{Deserialize, Serialize};
use std::path::Path;

pub mod bearing;
pub mod looseness;
pub mod misalignment;
pub mod rub;
pub mod unbalance;
pub use bearing::{BearingConfig, BearingInfo, DefectOrders};

/// The embedded default configuration (`configs/diagnosis.toml`).
pub const DEFAULT_CONFIG: &str = include_str!("../../configs/diagnosis.toml");

/// All settings and thresholds of the analyzer. Every key is required (a
/// `--config` file replaces the defaults as a whole); unknown keys are errors.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DiagnosisConfig {
    pub spectrum: SpectrumConfig,
    pub lines: LinesConfig,
    pub looseness: LoosenessConfig,
    pub unbalance: UnbalanceConfig,
    pub misalignment: MisalignmentConfig,
    pub rub: RubConfig,
    pub baseline: BaselineConfig,
    /// Rolling-element bearing defects on the envelope spectrum (optional
    /// in a `--config` file written before it existed: the defaults).
    #[serde(default)]
    pub bearing: BearingConfig,
}

/// Comparison with a healthy recording of the same machine (`--baseline`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineConfig {
    /// A line counts as grown when its amplitude is at least this multiple
    /// of the baseline's at the same order (default 3, about +10 dB).
    pub growth: f64,
    /// Weight of each growth signature in the looseness score.
    pub weight: f64,
}

/// Spectrum and peak settings.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SpectrumConfig {
    /// Wanted bin spacing, Hz (default 0.5); the segment is capped by the record.
    pub target_resolution_hz: f64,
    /// Segment overlap, fraction in `[0, 1)` (default 0.5).
    pub overlap: f64,
    /// Peaks kept per channel (default 10).
    pub max_peaks: usize,
    /// Peak threshold relative to the largest bin (default 0.002).
    pub min_rel_to_max: f64,
    /// Peak threshold over the median bin (default 10).
    pub min_over_median: f64,
    /// Peaks below this frequency (drift, AC-coupling settling) are not
    /// reported (default 2 Hz).
    pub min_frequency_hz: f64,
    /// Label tolerance in bins (default 2).
    pub label_tolerance_bins: f64,
}

/// When a discrete line counts as present.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LinesConfig {
    /// Combination-line amplitude over the noise floor (median bin),
    /// default 10.
    pub present_over_floor: f64,
    /// Local floor of an order line: median of the spectrum within this
    /// many bins each side, the line's own +-2 bins left out (default 20).
    #[serde(default = "default_local_halfwidth")]
    pub local_floor_halfwidth_bins: usize,
    /// An order line counts as present at this many dB over its local
    /// floor (default 10 dB: amplitude x 3.16). Ratios to a 1X below it are
    /// not applicable (ratios to noise mean nothing).
    #[serde(default = "default_line_db")]
    pub line_over_local_floor_db: f64,
    /// The band of the velocity shares (ISO 20816-1 broadband: 10-1000 Hz,
    /// 2-1000 Hz below 600 rpm), Hz; capped at 0.4 x the sample rate.
    #[serde(default = "default_band")]
    pub velocity_band_hz: [f64; 2],
}

fn default_local_halfwidth() -> usize {
    20
}
fn default_line_db() -> f64 {
    10.0
}
fn default_band() -> [f64; 2] {
    [10.0, 1000.0]
}

/// Pedestal looseness thresholds (defaults in `configs/diagnosis.toml`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LoosenessConfig {
    /// Weighted share of passed signatures needed (default 0.5).
    pub min_score: f64,
    /// 2X/1X displacement-equivalent at least (default 0.15).
    pub ratio_2x: f64,
    /// 3X/1X displacement-equivalent at least (default 0.05).
    pub ratio_3x: f64,
    /// Harmonics 2X..10X present over their local floor, at least (default
    /// 5 of 9).
    #[serde(default = "default_harmonics_present")]
    pub harmonics_present: usize,
    /// Half orders 1/2X, 3/2X, 5/2X present over their local floor, at
    /// least (default 2 of 3).
    #[serde(default = "default_half_orders_present")]
    pub half_orders_present: usize,
    /// |skewness| of the waveform at least (default 0.5).
    #[serde(default = "default_skewness")]
    pub skewness: f64,
    /// Tail asymmetry max(t, 1/t), `t = (q(1-p) - median) / (median -
    /// q(p))` with `p = 0.001`, at least (default 1.5).
    #[serde(default = "default_tail_asymmetry")]
    pub tail_asymmetry: f64,
    /// Kurtosis (3 for a Gaussian) at least (default 4): impulsiveness,
    /// evidence only (no family, no score: bearing defects are impulsive
    /// too).
    #[serde(default = "default_kurtosis")]
    pub kurtosis: f64,
    /// max(a, 1/a) of the waveform peak asymmetry at least (default 1.5).
    pub peak_asymmetry: f64,
    /// Plateau share at least (default 0.25).
    pub plateau_share: f64,
    /// Orbit minor/major at most (default 0.3).
    pub orbit_ratio: f64,
    /// Signature families (harmonics, half orders, combination lines,
    /// waveform asymmetry, orbit shape, baseline growth) that must each
    /// have a passing signature (default 2), the harmonic family always
    /// among them: harmonics alone are also the pattern of misalignment and
    /// of many healthy machines, so they never make the call on their own.
    pub min_signature_families: usize,
    pub weights: LoosenessWeights,
    pub severity: SeverityBands,
}

/// Weights of the looseness signatures in the score.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LoosenessWeights {
    pub ratio_2x: f64,
    pub ratio_3x: f64,
    #[serde(default = "w15")]
    pub harmonics_present: f64,
    #[serde(default = "w15")]
    pub half_orders_present: f64,
    #[serde(default = "w15")]
    pub skewness: f64,
    #[serde(default = "w10")]
    pub tail_asymmetry: f64,
    /// Kurtosis is evidence only: its weight is not used in the score.
    #[serde(default)]
    pub kurtosis: f64,
    pub combination_difference: f64,
    pub combination_sum: f64,
    pub peak_asymmetry: f64,
    pub plateau_share: f64,
    pub orbit_ratio: f64,
}

fn default_harmonics_present() -> usize {
    5
}
fn default_half_orders_present() -> usize {
    2
}
fn default_skewness() -> f64 {
    0.5
}
fn default_tail_asymmetry() -> f64 {
    1.5
}
fn default_kurtosis() -> f64 {
    4.0
}
fn w15() -> f64 {
    1.5
}
fn w10() -> f64 {
    1.0
}

/// Severity bands of the harmonic index `sqrt((2X/1X)^2 + (3X/1X)^2)`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SeverityBands {
    /// From here on `moderate` (default 0.3).
    pub moderate: f64,
    /// From here on `severe` (default 0.6).
    pub severe: f64,
}

/// Unbalance thresholds: "1X carries the vibration".
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct UnbalanceConfig {
    /// 1X share of the velocity power in the ISO band at least (default
    /// 0.5: 1X is most of the vibration).
    pub share_1x: f64,
    /// 1X/2X velocity at least (default 2).
    pub ratio_1x_over_2x: f64,
    /// 1X over its local floor at least, dB (default 20).
    pub line_over_floor_db: f64,
    /// Displacement channels with a length unit: 1X pk-pk above the
    /// ISO 7919-3 / ISO 20816-3 zone A/B boundary `S_pp = c / sqrt(rpm)`
    /// micrometres, `c` default 4800.
    pub zone_ab_coefficient_um: f64,
    /// Velocity and acceleration channels with a physical unit: 1X velocity
    /// above the ISO 20816-3 zone A/B boundary, mm/s RMS (default 1.4,
    /// group 2 on a rigid foundation).
    pub zone_ab_velocity_mm_s: f64,
    /// Weighted share needed (default 1: all applicable signatures).
    pub min_score: f64,
}

/// Misalignment thresholds: "2X carries the vibration".
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MisalignmentConfig {
    /// 2X/1X velocity at least (default 1: 2X at least 1X).
    pub ratio_2x_velocity: f64,
    /// 2X share of the velocity power in the ISO band at least (default 0.5).
    pub share_2x: f64,
    /// 2X over its local floor at least, dB (default 20).
    pub line_over_floor_db: f64,
    /// Weighted share needed (default 1).
    pub min_score: f64,
}

/// Rub thresholds.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RubConfig {
    /// max(1/2X, 1/3X)/1X displacement-equivalent at least (default 0.1).
    pub ratio_subharmonic: f64,
    /// Weighted share needed (default 1).
    pub min_score: f64,
}

impl DiagnosisConfig {
    /// Parses and checks a configuration text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, String> {
        let c: DiagnosisConfig = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        c.validate().map_err(|e| format!("{origin}: {e}"))?;
        Ok(c)
    }

    /// Reads a configuration file.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        Self::from_toml(&text, &path.display().to_string())
    }

    fn validate(&self) -> Result<(), String> {
        let s = &self.spectrum;
        if !(s.target_resolution_hz > 0.0) {
            return Err("spectrum.target_resolution_hz must be > 0".into());
        }
        if !(s.overlap >= 0.0 && s.overlap < 1.0) {
            return Err("spectrum.overlap must be in [0, 1)".into());
        }
        if !(s.label_tolerance_bins >= 0.0) {
            return Err("spectrum.label_tolerance_bins must be >= 0".into());
        }
        let e = &self.bearing;
        if !(e.envelope_resolution_hz > 0.0) {
            return Err("bearing.envelope_resolution_hz must be > 0".into());
        }
        if e.sk_windows.is_empty() || e.sk_windows.iter().any(|&w| w < 4) {
            return Err("bearing.sk_windows must list window lengths of at least 4 samples".into());
        }
        if !(e.slip_tolerance >= 0.0 && e.slip_tolerance < 0.2) {
            return Err("bearing.slip_tolerance must be in [0, 0.2)".into());
        }
        if e.floor_halfwidth_bins < 4 {
            return Err("bearing.floor_halfwidth_bins must be >= 4".into());
        }
        if !(1..=3).contains(&e.min_harmonics) {
            return Err("bearing.min_harmonics must be 1, 2 or 3".into());
        }
        e.check()?;
        let b = &self.looseness.severity;
        if !(b.moderate <= b.severe) {
            return Err("looseness.severity.moderate must be <= severe".into());
        }
        Ok(())
    }
}

impl Default for DiagnosisConfig {
    /// The embedded `configs/diagnosis.toml`.
    fn default() -> Self {
        Self::from_toml(DEFAULT_CONFIG, "configs/diagnosis.toml (embedded)")
            .expect("the embedded diagnosis config is valid")
    }
}

/// What a channel measures, for converting order ratios between
/// quantities: at order `n` of a shaft at `f1` Hz, `v = omega x = a / omega`
/// with `omega = 2 pi n f1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    Displacement,
    Velocity,
    Acceleration,
}

impl Quantity {
    /// From a channel kind (`proximity`, `velocity`, `accelerometer`).
    pub fn from_kind(kind: &str) -> Option<Self> {
        match kind {
            "proximity" => Some(Self::Displacement),
            "velocity" => Some(Self::Velocity),
            "accelerometer" => Some(Self::Acceleration),
            _ => None,
        }
    }

    /// Factor that turns an amplitude of this quantity at `omega` rad/s
    /// into velocity.
    pub fn to_velocity(self, omega: f64) -> f64 {
        match self {
            Self::Displacement => omega,
            Self::Velocity => 1.0,
            Self::Acceleration => 1.0 / omega,
        }
    }

    /// Factor that turns order `n`'s ratio to 1X into the
    /// displacement-equivalent ratio.
    pub fn displacement_ratio_factor(self, n: f64) -> f64 {
        match self {
            Self::Displacement => 1.0,
            Self::Velocity => 1.0 / n,
            Self::Acceleration => 1.0 / (n * n),
        }
    }

    /// Factor that turns order `n`'s ratio to 1X into the velocity ratio.
    pub fn velocity_ratio_factor(self, n: f64) -> f64 {
        match self {
            Self::Displacement => n,
            Self::Velocity => 1.0,
            Self::Acceleration => 1.0 / n,
        }
    }
}

/// One order line: amplitude (0-pk, channel units) and its local floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrderLine {
    /// Order of the shaft speed (1 = 1X, 0.5 = 1/2X).
    pub order: f64,
    pub amplitude: f64,
    /// Median of the spectrum around the line (see
    /// [`LinesConfig::local_floor_halfwidth_bins`]).
    pub floor: f64,
}

impl OrderLine {
    /// Amplitude over the local floor, dB (NaN when unknown).
    pub fn over_floor_db(&self) -> f64 {
        if self.amplitude > 0.0 && self.floor > 0.0 {
            20.0 * (self.amplitude / self.floor).log10()
        } else {
            f64::NAN
        }
    }
}

/// The rule inputs of one channel for one shaft.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelOrders {
    /// Channel name.
    pub channel: String,
    pub quantity: Quantity,
    /// Metres, m/s or m/s^2 per channel unit; None for an unknown unit
    /// (ratios and shares need none; absolute zones are then skipped).
    pub si_scale: Option<f64>,
    /// The shaft's 1X, Hz.
    pub shaft_hz: f64,
    /// 1X..10X (index `n - 1`); NaN amplitudes beyond the spectrum.
    pub harmonics: Vec<OrderLine>,
    /// 1/2X, 3/2X, 5/2X.
    pub half_orders: Vec<OrderLine>,
    /// 1/3X.
    pub third: OrderLine,
    /// `X2-X1` and `X1+X2` (NaN for a single-shaft machine).
    pub difference: f64,
    pub sum: f64,
    /// Median bin of the whole spectrum (noise floor).
    pub floor: f64,
    /// Mean-square velocity in the ISO band (channel units converted to
    /// velocity, squared); NaN when the band is empty.
    pub band_velocity_ms: f64,
    /// AC RMS of the waveform.
    pub rms: f64,
    /// Waveform skewness, kurtosis (3 for a Gaussian), crest factor and
    /// tail asymmetry max(t, 1/t) (see [`LoosenessConfig::tail_asymmetry`]).
    pub skewness: f64,
    pub kurtosis: f64,
    pub crest: f64,
    pub tail_asymmetry: f64,
    /// Displacement channels only: (peak asymmetry, plateau share = max of
    /// low/high).
    pub shape: Option<(f64, f64)>,
}

impl ChannelOrders {
    /// Line of order `n` (1..=10).
    pub fn x(&self, n: usize) -> OrderLine {
        self.harmonics.get(n - 1).copied().unwrap_or(OrderLine {
            order: n as f64,
            amplitude: f64::NAN,
            floor: f64::NAN,
        })
    }

    /// Whether the line stands `db` over its local floor.
    pub fn present(l: &OrderLine, db: f64) -> bool {
        l.over_floor_db() >= db
    }

    /// Displacement-equivalent ratio of line `l` to 1X; NaN (not
    /// applicable) when 1X is not `db` over its local floor.
    pub fn displacement_ratio(&self, l: &OrderLine, db: f64) -> f64 {
        let x1 = self.x(1);
        if !Self::present(&x1, db) {
            return f64::NAN;
        }
        l.amplitude / x1.amplitude * self.quantity.displacement_ratio_factor(l.order)
    }

    /// Velocity ratio of line `l` to 1X (1X may be at its floor: a line
    /// over noise is then a lower bound of the true ratio).
    pub fn velocity_ratio(&self, l: &OrderLine) -> f64 {
        let x1 = self.x(1);
        let a1 = x1.amplitude.max(x1.floor);
        if !(a1 > 0.0) {
            return f64::NAN;
        }
        l.amplitude / a1 * self.quantity.velocity_ratio_factor(l.order)
    }

    /// Share of the band's mean-square velocity carried by line `l`.
    pub fn velocity_share(&self, l: &OrderLine) -> f64 {
        let omega = 2.0 * std::f64::consts::PI * l.order * self.shaft_hz;
        let v = l.amplitude * self.quantity.to_velocity(omega);
        if !(self.band_velocity_ms > 0.0) || !v.is_finite() {
            return f64::NAN;
        }
        (0.5 * v * v / self.band_velocity_ms).min(1.0)
    }
}

/// What a location offers to the rules.
#[derive(Debug, Clone, PartialEq)]
pub struct LocationInput {
    /// E.g. `node 13`, `pedestal inner_roller_pedestal`.
    pub location: String,
    /// Shaft whose orders are examined.
    pub shaft: String,
    /// Its speed, rpm.
    pub speed_rpm: f64,
    pub channels: Vec<ChannelOrders>,
    /// Orbit minor/major of an X-Y pair here.
    pub orbit_ratio: Option<f64>,
    /// The same channels in a healthy baseline recording (`--baseline`),
    /// matched by channel name; empty without one.
    pub baseline: Vec<ChannelOrders>,
}

impl LocationInput {
    /// Current / baseline of `f` on the same channel (a line absent from
    /// the baseline counts from its floor), the largest over the channels.
    pub fn growth(&self, f: impl Fn(&ChannelOrders) -> OrderLine) -> (f64, Option<String>) {
        best(&self.channels, |c| {
            self.baseline
                .iter()
                .find(|b| b.channel == c.channel)
                .map_or(f64::NAN, |b| {
                    let (now, then) = (f(c), f(b));
                    now.amplitude / then.amplitude.max(then.floor)
                })
        })
    }
}

/// One row of an evidence table.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Evidence {
    pub signature: String,
    /// Channel the value comes from.
    pub channel: Option<String>,
    /// The measured value; null: not applicable (left out of the score).
    pub measured: f64,
    /// `>=` or `<=`.
    #[schemars(extend("enum" = [">=", "<="]))]
    pub comparison: String,
    pub threshold: f64,
    pub pass: bool,
    pub weight: f64,
    /// Must pass for the fault to be declared.
    pub required: bool,
}

/// A diagnosis at a location for a shaft.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Finding {
    pub location: String,
    pub shaft: String,
    /// `normal`, `not_assessed`, `pedestal_looseness`, `unbalance`,
    /// `misalignment`, `rub`, `bearing_*`.
    #[schemars(extend("enum" = [
        "normal", "not_assessed", "pedestal_looseness", "unbalance", "misalignment", "rub",
        "bearing_outer_race", "bearing_inner_race", "bearing_rolling_element", "bearing_cage",
        "bearing_defect"
    ]))]
    pub fault: String,
    /// `slight`, `moderate`, `severe` (looseness only).
    #[schemars(extend("enum" = ["slight", "moderate", "severe", null]))]
    pub severity: Option<String>,
    /// Harmonic index behind the severity (looseness only).
    pub severity_index: Option<f64>,
    /// Weighted share of passed signatures of this rule.
    #[schemars(range(min = 0, max = 1))]
    pub score: f64,
    /// 0..1.
    #[schemars(range(min = 0, max = 1))]
    pub confidence: f64,
    pub evidence: Vec<Evidence>,
    /// Why a location is `not_assessed`, or other remarks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// Largest value of `f` over the channels (NaN-safe), with its channel.
pub fn best(chs: &[ChannelOrders], f: impl Fn(&ChannelOrders) -> f64) -> (f64, Option<String>) {
    let mut out = (f64::NAN, None);
    for c in chs {
        let v = f(c);
        if v.is_finite() && !(v <= out.0) {
            out = (v, Some(c.channel.clone()));
        }
    }
    out
}

/// An evidence row: `measured >= threshold` (`ge`) or `<=`.
pub fn ev(
    signature: &str,
    (measured, channel): (f64, Option<String>),
    ge: bool,
    threshold: f64,
    weight: f64,
    required: bool,
) -> Evidence {
    let pass = if ge {
        measured >= threshold
    } else {
        measured <= threshold
    };
    Evidence {
        signature: signature.into(),
        channel,
        measured,
        comparison: if ge { ">=" } else { "<=" }.into(),
        threshold,
        pass,
        weight,
        required,
    }
}

/// (score, all required passed). Rows with a non-finite measurement are not
/// applicable and left out of the score; a required row not applicable
/// fails the rule.
pub fn score(rows: &[Evidence]) -> (f64, bool) {
    let (mut got, mut total, mut req) = (0.0, 0.0, true);
    for r in rows {
        if !r.measured.is_finite() {
            req &= !r.required;
            continue;
        }
        total += r.weight;
        if r.pass {
            got += r.weight;
        } else if r.required {
            req = false;
        }
    }
    (if total > 0.0 { got / total } else { 0.0 }, req)
}

/// Whether any row of the rule could be evaluated.
fn applicable(rows: &[Evidence]) -> bool {
    rows.iter()
        .any(|r| r.measured.is_finite() && r.weight > 0.0)
}

pub(crate) fn finding(
    loc: &LocationInput,
    fault: &str,
    s: f64,
    evidence: Vec<Evidence>,
) -> Finding {
    Finding {
        location: loc.location.clone(),
        shaft: loc.shaft.clone(),
        fault: fault.into(),
        severity: None,
        severity_index: None,
        score: s,
        confidence: s.clamp(0.0, 1.0),
        evidence,
        note: None,
    }
}

/// Evaluates every rule at one location. Returns the declared faults; else
/// a single `normal` finding (with the looseness evidence), or
/// `not_assessed` when no rule had a single applicable signature.
pub fn diagnose(loc: &LocationInput, cfg: &DiagnosisConfig) -> Vec<Finding> {
    let loose = looseness::evaluate(loc, cfg);
    let unb = unbalance::evaluate(loc, cfg);
    let mis = misalignment::evaluate(loc, cfg);
    let rub = rub::evaluate(loc, cfg);
    // A location is assessed when the shaft shows at all: some order line
    // over its floor on some channel (else every ratio is to noise).
    let db = cfg.lines.line_over_local_floor_db;
    let shaft_seen = loc.channels.iter().any(|c| {
        c.harmonics
            .iter()
            .chain(&c.half_orders)
            .any(|l| ChannelOrders::present(l, db))
    });
    let any_rows = shaft_seen
        && [&loose.rows, &unb.rows, &mis.rows, &rub.rows]
            .iter()
            .any(|r| applicable(r));
    let mut out = Vec::new();
    let is_loose = loose.finding.is_some();
    out.extend(loose.finding);
    if !is_loose {
        // A loose pedestal's impacts also make a strong 1X or subharmonics:
        // looseness explains them.
        out.extend(unb.finding);
        out.extend(rub.finding);
    }
    out.extend(mis.finding);
    if out.is_empty() {
        if !any_rows {
            let mut f = finding(loc, "not_assessed", 0.0, loose.rows);
            f.confidence = 0.0;
            f.note = Some(format!(
                "no shaft-order line (1X-10X, 1/2X, 3/2X, 5/2X of {} at {:.1} rpm) stands \
                 {db} dB over its local floor on any channel here: the rules would compare noise",
                loc.shaft, loc.speed_rpm
            ));
            out.push(f);
        } else {
            // Confidence in `normal`: how far the looseness pattern is from
            // being met.
            let mut f = finding(loc, "normal", 1.0 - loose.score, loose.rows);
            f.confidence = (1.0 - loose.score).clamp(0.0, 1.0);
            out.push(f);
        }
    }
    out
}

/// The channel a `best` result names (all channels when it names none):
/// the rows of a one-channel rule come from it.
pub(crate) fn chosen(loc: &LocationInput, by: &(f64, Option<String>)) -> Vec<ChannelOrders> {
    let c: Vec<ChannelOrders> = loc
        .channels
        .iter()
        .filter(|c| by.1.as_deref() == Some(c.channel.as_str()))
        .cloned()
        .collect();
    if c.is_empty() {
        loc.channels.clone()
    } else {
        c
    }
}

/// The outcome of a "this line carries the vibration" rule (unbalance,
/// misalignment): it fires when every required row passes and the score
/// reaches `min_score`; confidence 0.5 at the threshold share, 1 at a share
/// of 1.
pub(crate) fn share_rule(
    loc: &LocationInput,
    fault: &str,
    rows: Vec<Evidence>,
    min_score: f64,
    share: f64,
    threshold: f64,
) -> RuleOutcome {
    let (s, req) = score(&rows);
    let finding = (req && s >= min_score).then(|| {
        let mut f = finding(loc, fault, s, rows.clone());
        f.confidence =
            (0.5 + 0.5 * (share - threshold) / (1.0 - threshold).max(1e-9)).clamp(0.0, 1.0);
        f
    });
    RuleOutcome {
        rows,
        score: s,
        finding,
    }
}

/// A rule's outcome: its evidence rows, score, and the finding when it fires.
pub struct RuleOutcome {
    pub rows: Vec<Evidence>,
    pub score: f64,
    pub finding: Option<Finding>,
}
