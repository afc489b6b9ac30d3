//! Rolling-element bearings: defect orders from the geometry, where the
//! bearings sit (carried in the `rig` metadata of a log as `bearings`), and
//! the bearing-defect rule on the envelope spectrum (docs/diagnosis.md,
//! "Bearing defects").

use super::{Evidence, Finding};
use crate::analysis::envelope::EnvelopeAnalysis;
use serde::{Deserialize, Serialize};

/// Defect frequencies in orders of the shaft speed (outer race fixed,
/// inner race turning with the shaft).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct DefectOrders {
    /// Ball pass frequency, outer race.
    pub bpfo: f64,
    /// Ball pass frequency, inner race.
    pub bpfi: f64,
    /// Ball (rolling element) spin frequency; a spall on a ball strikes
    /// both races once per spin revolution, so its envelope line is 2 BSF
    /// (CWRU's tables quote that 2 BSF as "BSF", 4.7135 for the 6205).
    pub bsf: f64,
    /// Fundamental train (cage) frequency.
    pub ftf: f64,
}

impl DefectOrders {
    /// Standard kinematics (no slip): with `n` elements of diameter `d` on
    /// pitch diameter `pd` at contact angle `a`, r = d/pd cos a:
    /// FTF = (1 - r)/2, BPFO = n FTF, BPFI = n (1 + r)/2,
    /// BSF = pd/(2d) (1 - r^2).
    pub fn from_geometry(n: u32, d: f64, pd: f64, contact_angle_deg: f64) -> DefectOrders {
        let r = d / pd * contact_angle_deg.to_radians().cos();
        let ftf = 0.5 * (1.0 - r);
        DefectOrders {
            bpfo: n as f64 * ftf,
            bpfi: n as f64 * 0.5 * (1.0 + r),
            bsf: pd / (2.0 * d) * (1.0 - r * r),
            ftf,
        }
    }
}

/// A bearing at a measuring plane, as the `rig` metadata carries it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct BearingInfo {
    /// Measuring plane / pedestal name at its housing.
    pub plane: Option<String>,
    /// Or the rotor node there.
    pub node: Option<u32>,
    /// Geometry, when given.
    pub rolling_elements: Option<u32>,
    pub element_diameter_m: Option<f64>,
    pub pitch_diameter_m: Option<f64>,
    pub contact_angle_deg: Option<f64>,
    /// The defect orders used (from the geometry, or as given).
    pub orders: DefectOrders,
}

impl BearingInfo {
    /// Location name as the analyzer writes it (`node 13`, `pedestal X`).
    pub fn matches(&self, node: Option<i64>, pedestal: Option<&str>) -> bool {
        match (self.node, &self.plane) {
            (Some(n), _) if node == Some(n as i64) => true,
            (_, Some(p)) => pedestal == Some(p.as_str()),
            _ => false,
        }
    }
    /// `plane drive_end` / `node 13`.
    pub fn describe(&self) -> String {
        match (&self.plane, self.node) {
            (Some(p), _) => format!("plane {p}"),
            (None, Some(n)) => format!("node {n}"),
            _ => "?".into(),
        }
    }
}

/// Bearing-defect thresholds (`[bearing]` of `configs/diagnosis.toml`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BearingConfig {
    /// Envelope-spectrum bin spacing wanted, Hz (capped by the record).
    pub envelope_resolution_hz: f64,
    /// STFT window lengths (samples) of the spectral kurtosis.
    pub sk_windows: Vec<usize>,
    /// Smallest demodulation band, in multiples of the highest fundamental
    /// defect frequency (the band must hold the line and its sidebands).
    pub min_band_over_defect: f64,
    /// Slip tolerance: the line is searched within +-this fraction of its
    /// kinematic frequency (at least +-1 bin).
    pub slip_tolerance: f64,
    /// Local floor: median of the bins within +-this many bins of the line,
    /// the search window (+1 bin) excluded.
    pub floor_halfwidth_bins: usize,
    /// A line counts as found at this many dB over its local floor.
    pub line_over_floor_db: f64,
    /// Lines of the defect's harmonic series (1x..3x) that must be found,
    /// the fundamental (for a rolling element: 2 BSF) included.
    pub min_harmonics: usize,
    /// Sidebands +-m 1X (inner race) and +-m FTF (rolling element) that a
    /// declared defect is taken to make, m up to this: they explain the
    /// lines of a weaker series that coincide with them.
    #[serde(default = "default_load_zone_sidebands")]
    pub load_zone_sidebands: usize,
    /// Averages the fine envelope spectrum (bins as narrow as the FTF slip
    /// window) must hold for the cage series to be measured.
    #[serde(default = "default_ftf_min_averages")]
    pub ftf_min_averages: usize,
}

fn default_load_zone_sidebands() -> usize {
    3
}

fn default_ftf_min_averages() -> usize {
    5
}

impl BearingConfig {
    /// Checks of the keys not covered by `DiagnosisConfig::validate`.
    pub fn check(&self) -> Result<(), String> {
        if self.load_zone_sidebands > 10 {
            return Err("bearing.load_zone_sidebands must be 0..=10".into());
        }
        if self.ftf_min_averages < 1 {
            return Err("bearing.ftf_min_averages must be >= 1".into());
        }
        if !(self.line_over_floor_db.is_finite() && self.line_over_floor_db > 0.0) {
            return Err("bearing.line_over_floor_db must be > 0".into());
        }
        if !(self.min_band_over_defect.is_finite() && self.min_band_over_defect > 0.0) {
            return Err("bearing.min_band_over_defect must be > 0".into());
        }
        Ok(())
    }
}

impl Default for BearingConfig {
    fn default() -> Self {
        super::DiagnosisConfig::default().bearing
    }
}

/// One measured envelope line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EnvelopeLine {
    /// Kinematic (or predicted) frequency, Hz.
    pub expected_hz: f64,
    /// Where the peak was found in the search window, Hz (the peak bin
    /// refined by a parabola through the log amplitudes of it and its
    /// neighbours).
    pub found_hz: f64,
    /// Line over local floor, dB.
    pub over_floor_db: f64,
}

impl EnvelopeLine {
    fn nan(f: f64) -> EnvelopeLine {
        EnvelopeLine {
            expected_hz: f,
            found_hz: f64::NAN,
            over_floor_db: f64::NAN,
        }
    }
    /// Stands at least `t` dB over its floor.
    pub fn found(&self, t: f64) -> bool {
        self.over_floor_db.is_finite() && self.over_floor_db >= t
    }
}

/// Amplitude of the largest local maximum within `+-tol` of `f` over the
/// local median floor, dB (-inf when the window holds no local maximum).
/// The window is the kinematic slip window `+-slip_tolerance f` (at least
/// +-1 bin).
pub fn line_over_floor(spec: &[f64], df: f64, f: f64, cfg: &BearingConfig) -> EnvelopeLine {
    if !(f > 0.0 && df > 0.0) {
        return EnvelopeLine::nan(f);
    }
    peak_over_floor(spec, df, f, cfg.slip_tolerance * f / df, cfg)
}

/// As [`line_over_floor`], searched within `+-tol_hz` of a predicted
/// frequency (at least +-1 bin): harmonics and sidebands of a line
/// already found.
pub fn line_near(spec: &[f64], df: f64, f: f64, tol_hz: f64, cfg: &BearingConfig) -> EnvelopeLine {
    if !(f > 0.0 && df > 0.0) {
        return EnvelopeLine::nan(f);
    }
    peak_over_floor(spec, df, f, tol_hz / df, cfg)
}

fn peak_over_floor(
    spec: &[f64],
    df: f64,
    f: f64,
    tol_bins: f64,
    cfg: &BearingConfig,
) -> EnvelopeLine {
    let c = f / df;
    let tol = tol_bins.max(1.0);
    let lo = (c - tol).floor().max(1.0) as usize;
    let hi = (c + tol).ceil() as usize;
    let w = cfg.floor_halfwidth_bins;
    if hi + w + 1 >= spec.len() || lo < 2 {
        return EnvelopeLine::nan(f);
    }
    // The largest local maximum in the window: the skirt of a line just
    // outside it is no line of its own.
    let mut k = None;
    for j in lo..=hi {
        if spec[j] >= spec[j - 1]
            && spec[j] >= spec[j + 1]
            && k.is_none_or(|i: usize| spec[j] > spec[i])
        {
            k = Some(j);
        }
    }
    let Some(k) = k else {
        // monotonic over the window: no line, read at the centre
        let k = c.round() as usize;
        return EnvelopeLine {
            expected_hz: f,
            found_hz: k as f64 * df,
            over_floor_db: -f64::INFINITY,
        };
    };
    let mut floor: Vec<f64> = (lo.saturating_sub(w + 1).max(1)..lo - 1)
        .chain(hi + 2..=hi + 1 + w)
        .map(|j| spec[j])
        .collect();
    if floor.len() < 4 {
        return EnvelopeLine::nan(f);
    }
    floor.sort_by(f64::total_cmp);
    let m = floor[floor.len() / 2];
    // Parabola through the log amplitudes of the peak and its neighbours
    // (Hann window: within ~0.1 bin of the true frequency of a lone line).
    let (a, b, g) = (spec[k - 1].ln(), spec[k].ln(), spec[k + 1].ln());
    let den = a - 2.0 * b + g;
    let delta = if den < 0.0 && den.is_finite() {
        (0.5 * (a - g) / den).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    EnvelopeLine {
        expected_hz: f,
        found_hz: (k as f64 + delta) * df,
        over_floor_db: 20.0 * (spec[k] / m).log10(),
    }
}

/// Search half-width, Hz, of the `k`-th harmonic of a line found at a
/// refined frequency (uncertain by about a quarter bin, which the
/// harmonic multiplies) plus half a bin for its own peak bin, plus `m`
/// modulation spacings of uncertainty `sigma_mod` each (at least one bin).
fn derived_tol(df: f64, k: f64, m: f64, sigma_mod: f64) -> f64 {
    (df * (0.5 + 0.25 * k) + m.abs() * sigma_mod).max(df)
}

/// What the bearing rule needs at one location.
#[derive(Debug, Clone)]
pub struct BearingInput<'a> {
    pub location: String,
    pub shaft: String,
    /// Shaft speed, Hz.
    pub shaft_hz: f64,
    pub bearing: &'a BearingInfo,
    /// Envelope analyses of the accelerometer channels there.
    pub channels: Vec<(String, &'a EnvelopeAnalysis)>,
}

/// The four defect types: fault name, label, fundamental (orders of the
/// shaft), sideband spacing (orders; 0 = none), sideband label.
fn defects(o: &DefectOrders) -> [(&'static str, &'static str, f64, f64, &'static str); 4] {
    [
        ("bearing_outer_race", "BPFO", o.bpfo, 0.0, ""),
        ("bearing_inner_race", "BPFI", o.bpfi, 1.0, "1X"),
        ("bearing_rolling_element", "2BSF", 2.0 * o.bsf, o.ftf, "FTF"),
        ("bearing_cage", "FTF", o.ftf, 0.0, ""),
    ]
}

/// The lines of one defect type measured on one channel's envelope
/// spectrum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeriesLines {
    pub fault: &'static str,
    /// `BPFO`, `BPFI`, `2BSF`, `FTF`.
    pub label: &'static str,
    /// 1x, 2x, 3x of the fundamental: the fundamental in its slip window,
    /// the harmonics at 2x and 3x the fundamental found (in their slip
    /// windows when it was not found).
    pub lines: Vec<EnvelopeLine>,
    /// `1X` (inner race), `FTF` (rolling element) or empty.
    pub sideband_label: &'static str,
    /// Sidebands -/+ the spacing around each of the three lines, labelled
    /// e.g. `2xBPFI-1X`.
    pub sidebands: Vec<(String, EnvelopeLine)>,
    /// Bin spacing of the spectrum measured, Hz.
    pub df: f64,
    /// Why the series could not be measured (bins wider than the slip
    /// window; record too short for the fine spectrum).
    pub not_measured: Option<String>,
}

impl SeriesLines {
    pub fn line_label(&self, h: usize) -> String {
        if h == 0 {
            self.label.to_string()
        } else {
            format!("{}x{}", h + 1, self.label)
        }
    }
}

/// Measures the four defect series (and their sidebands) on one channel.
/// The cage (FTF, ~0.4 X) is measured on the fine spectrum of the
/// envelope when the record holds `ftf_min_averages` averages of it:
/// its slip window is narrower than a bin of the main spectrum.
pub fn measure_series(
    env: &EnvelopeAnalysis,
    shaft_hz: f64,
    orders: &DefectOrders,
    cfg: &BearingConfig,
) -> Vec<SeriesLines> {
    let t = cfg.line_over_floor_db;
    let ftf_hz = orders.ftf * shaft_hz;
    let mut out = Vec::new();
    for (fault, label, order, sb, sb_label) in defects(orders) {
        let f0 = order * shaft_hz;
        let mut spec: &[f64] = &env.spectrum;
        let mut df = env.df;
        let mut not_measured = None;
        if df > 2.0 * cfg.slip_tolerance * f0 {
            match &env.fine {
                Some(fine)
                    if fine.averages >= cfg.ftf_min_averages
                        && fine.df <= 2.0 * cfg.slip_tolerance * f0 =>
                {
                    spec = &fine.spectrum;
                    df = fine.df;
                }
                _ => {
                    let need = 1.0 / (2.0 * cfg.slip_tolerance * f0);
                    not_measured = Some(format!(
                        "{label} {f0:.2} Hz: its +-{:.0} % slip window needs bins of {:.2} Hz \
                         ({need:.1} s segments), {} averages of them need {:.1} s of record",
                        100.0 * cfg.slip_tolerance,
                        1.0 / need,
                        cfg.ftf_min_averages,
                        need * (cfg.ftf_min_averages as f64 + 1.0) / 2.0
                    ));
                }
            }
        }
        let nan3 = || (1..=3).map(|h| EnvelopeLine::nan(h as f64 * f0)).collect();
        let (lines, sidebands) = if not_measured.is_some() {
            (nan3(), Vec::new())
        } else {
            let l1 = line_over_floor(spec, df, f0, cfg);
            let mut lines = vec![l1];
            for h in 2..=3 {
                let hf = h as f64;
                lines.push(if l1.found(t) {
                    let mut l = line_near(
                        spec,
                        df,
                        hf * l1.found_hz,
                        derived_tol(df, hf, 0.0, 0.0),
                        cfg,
                    );
                    l.expected_hz = hf * f0;
                    l
                } else {
                    line_over_floor(spec, df, hf * f0, cfg)
                });
            }
            let mut sidebands = Vec::new();
            if sb > 0.0 {
                let s = sb * shaft_hz;
                // FTF slips with the elements; 1X is the speed measured.
                let sigma = if sb_label == "FTF" {
                    cfg.slip_tolerance * ftf_hz
                } else {
                    0.0
                };
                for (h, l) in lines.iter().enumerate() {
                    let hf = (h + 1) as f64;
                    let (c, tol) = if l.found(t) {
                        (l.found_hz, derived_tol(df, 1.0, 1.0, sigma))
                    } else if l1.found(t) {
                        (hf * l1.found_hz, derived_tol(df, hf, 1.0, sigma))
                    } else {
                        (hf * f0, cfg.slip_tolerance * hf * f0 + sigma)
                    };
                    for sign in [-1.0, 1.0] {
                        let mut x = line_near(spec, df, c + sign * s, tol, cfg);
                        x.expected_hz = hf * f0 + sign * s;
                        sidebands.push((
                            format!(
                                "{}{}{sb_label}",
                                if h == 0 {
                                    label.to_string()
                                } else {
                                    format!("{}x{label}", h + 1)
                                },
                                if sign < 0.0 { "-" } else { "+" }
                            ),
                            x,
                        ));
                    }
                }
            }
            (lines, sidebands)
        };
        out.push(SeriesLines {
            fault,
            label,
            lines,
            sideband_label: sb_label,
            sidebands,
            df,
            not_measured,
        });
    }
    out
}

/// A line of a declared defect's family: frequency, search half-width
/// (Hz), label.
type FamilyLine = (f64, f64, String);

/// The lines a declared defect makes in the envelope spectrum, from its
/// fundamental as found (Randall & Antoni 2011, sec. 2): (frequency,
/// search half-width, label).
/// - outer race (fixed race, defect in a fixed place of the load zone)
///   and cage: the harmonics k BPFO (k FTF);
/// - inner race: k BPFI +- m 1X, |m| <= `load_zone_sidebands`, the
///   defect passing through the load zone once a revolution, and the
///   1X harmonics m 1X of that modulation;
/// - rolling element: the harmonics of BSF (the spall strikes the two
///   races in turn: even ones stronger) +- m FTF, the ball carried through
///   the load zone by the cage, and the FTF harmonics m FTF.
fn family(
    c: &Candidate,
    shaft_hz: f64,
    ftf_hz: f64,
    fmax: f64,
    cfg: &BearingConfig,
) -> Vec<FamilyLine> {
    let f1 = c.f1;
    let df = c.df;
    let m_max = cfg.load_zone_sidebands as i64;
    let mut out = Vec::new();
    let sigma_ftf = cfg.slip_tolerance * ftf_hz;
    // (harmonic step, harmonic index per step, modulations (spacing,
    // uncertainty, label))
    let (step, per, mods): (f64, f64, Vec<(f64, f64, &str)>) = match c.fault {
        "bearing_inner_race" => (
            f1,
            1.0,
            vec![(shaft_hz, 0.0, "1X"), (ftf_hz, sigma_ftf, "FTF")],
        ),
        "bearing_outer_race" => (f1, 1.0, vec![(ftf_hz, sigma_ftf, "FTF")]),
        // BSF = 2BSF / 2: its multiples j BSF
        "bearing_rolling_element" => (0.5 * f1, 0.5, vec![(ftf_hz, sigma_ftf, "FTF")]),
        _ => (f1, 1.0, vec![]),
    };
    let kmax = (fmax / step).ceil() as i64 + 1;
    let mut combos: Vec<(i64, f64, f64, &str)> = vec![(0, 0.0, 0.0, "")];
    for &(spacing, sigma, sl) in &mods {
        for m in -m_max..=m_max {
            if m != 0 {
                combos.push((m, spacing, sigma, sl));
            }
        }
    }
    for k in 0..=kmax {
        for &(m, spacing, sigma, sl) in &combos {
            if k == 0 && m <= 0 {
                continue;
            }
            let f = k as f64 * step + m as f64 * spacing;
            if f <= 0.0 || f > fmax {
                continue;
            }
            let base = match (c.fault, k) {
                (_, 0) => String::new(),
                ("bearing_rolling_element", 1) => "BSF".into(),
                ("bearing_rolling_element", k) if k % 2 == 0 => {
                    if k == 2 {
                        "2BSF".into()
                    } else {
                        format!("{}x2BSF", k / 2)
                    }
                }
                ("bearing_rolling_element", k) => format!("{k}BSF"),
                (_, 1) => c.label.to_string(),
                (_, k) => format!("{k}x{}", c.label),
            };
            let label = match m {
                0 => base,
                m if k == 0 => format!("{m}x{sl}"),
                m => format!("{base}{}{}{sl}", if m < 0 { "-" } else { "+" }, {
                    let a = m.abs();
                    if a == 1 { String::new() } else { a.to_string() }
                }),
            };
            out.push((f, derived_tol(df, k as f64 * per, m as f64, sigma), label));
        }
    }
    out
}

fn row(
    signature: String,
    channel: &str,
    measured: f64,
    threshold: f64,
    weight: f64,
    required: bool,
) -> Evidence {
    Evidence {
        signature,
        channel: Some(channel.to_string()),
        measured,
        comparison: ">=".into(),
        threshold,
        pass: measured >= threshold,
        weight,
        required,
    }
}

struct Candidate {
    fault: &'static str,
    /// All three lines of the series found.
    complete: bool,
    label: &'static str,
    sb_label: &'static str,
    /// Fundamental over floor, dB (-inf if not measurable).
    key: f64,
    /// The fundamental as found, Hz.
    f1: f64,
    rows: Vec<Evidence>,
    declared: bool,
    /// Lines found (>= threshold): (label, found Hz, is a sideband).
    found: Vec<(String, f64, bool)>,
    channel: String,
    df: f64,
}

/// Evaluates the four bearing-defect types on the envelope spectra of the
/// channels at a bearing: returns the declared faults (each with its
/// evidence from the channel where it is strongest).
///
/// Per type: the fundamental (a rolling element: 2 BSF) found in its slip
/// window (required), at least `min_harmonics` of its 1x..3x found, the
/// harmonics at 2x and 3x the fundamental found (required); sidebands
/// (+-1X around the BPFI lines for the inner race, as evidence; +-FTF
/// around the 2 BSF lines for a rolling element, required: the cage
/// carries the faulty element in and out of the load zone). Then the
/// declared types are taken strongest fundamental first, and a weaker
/// one keeps only the lines that the family of a stronger declared one
/// (its harmonics, sidebands and modulation lines, see [`family`]) does
/// not explain: its fundamental and `min_harmonics` lines of its own, and
/// (inner race, rolling element) one sideband of its own signature.
pub fn diagnose_bearing(inp: &BearingInput, cfg: &BearingConfig) -> Vec<Finding> {
    let t = cfg.line_over_floor_db;
    let o = &inp.bearing.orders;
    let ftf_hz = o.ftf * inp.shaft_hz;
    let mut best: Vec<Option<Candidate>> = (0..4).map(|_| None).collect();
    for (name, env) in &inp.channels {
        let measured = measure_series(env, inp.shaft_hz, o, cfg);
        for (slot, s) in best.iter_mut().zip(measured) {
            let c = candidate(&s, name, env, cfg);
            if slot
                .as_ref()
                .is_none_or(|b| (c.declared, c.key) > (b.declared, b.key))
            {
                *slot = Some(c);
            }
        }
    }
    let mut cands: Vec<Candidate> = best.into_iter().flatten().collect();
    let fmax = cands
        .iter()
        .flat_map(|c| c.found.iter().map(|x| x.1))
        .fold(0.0, f64::max)
        + 1.0;
    // Strongest declared series first; weaker ones keep only lines the
    // stronger families do not explain.
    let mut order: Vec<usize> = (0..cands.len()).filter(|&i| cands[i].declared).collect();
    order.sort_by(|&a, &b| cands[b].key.total_cmp(&cands[a].key));
    let mut kept: Vec<usize> = Vec::new();
    for &i in &order {
        if kept.is_empty() {
            kept.push(i);
            continue;
        }
        let fams: Vec<(&str, Vec<FamilyLine>)> = kept
            .iter()
            .map(|&k| {
                (
                    cands[k].label,
                    family(&cands[k], inp.shaft_hz, ftf_hz, fmax, cfg),
                )
            })
            .collect();
        let df_i = cands[i].df;
        let explain = |g: f64| -> Option<String> {
            fams.iter().find_map(|(lab, fam)| {
                fam.iter()
                    .find(|(p, tol, _)| (g - p).abs() <= tol.max(df_i))
                    .map(|(_, _, l)| format!("{l} of {lab}"))
            })
        };
        let c = &cands[i];
        let mut own_lines = 0;
        let mut own_sb = 0;
        let mut fundamental_explained = None;
        let mut notes = Vec::new();
        for (h, (label, g, is_sb)) in c.found.iter().enumerate() {
            match explain(*g) {
                Some(e) => {
                    if h == 0 {
                        fundamental_explained = Some(e.clone());
                    }
                    notes.push(format!("{label} {g:.1} Hz = {e}"));
                }
                None if *is_sb => own_sb += 1,
                None => own_lines += 1,
            }
        }
        let needs_sb = !c.sb_label.is_empty();
        let ok = fundamental_explained.is_none()
            && own_lines >= cfg.min_harmonics
            && (!needs_sb || own_sb >= 1);
        let channel = c.channel.clone();
        let label = c.label;
        let sb_label = c.sb_label;
        let signature = format!(
            "lines of the {label} series found and not explained by a stronger declared series \
             (fundamental {}{}; explained: {})",
            if fundamental_explained.is_some() {
                "explained"
            } else {
                "its own"
            },
            if needs_sb {
                format!(", {own_sb} {sb_label} sideband(s) of its own, 1 required")
            } else {
                String::new()
            },
            if notes.is_empty() {
                "none".to_string()
            } else {
                notes.join("; ")
            }
        );
        let measured = if fundamental_explained.is_some() {
            0.0
        } else {
            own_lines as f64
        };
        let cm = &mut cands[i];
        cm.rows.push(Evidence {
            signature,
            channel: Some(channel),
            measured,
            comparison: ">=".into(),
            threshold: cfg.min_harmonics as f64,
            pass: ok,
            weight: 0.0,
            required: true,
        });
        if ok {
            kept.push(i);
        } else {
            cm.declared = false;
        }
    }
    // A type is named when its whole series (3 of 3) stands; found on
    // `min_harmonics` lines only, a defect is declared without a type
    // (`bearing_defect`) unless a complete type is declared beside it.
    let complete: Vec<usize> = kept
        .iter()
        .copied()
        .filter(|&i| cands[i].complete)
        .collect();
    let mut out = Vec::new();
    if complete.is_empty() && !kept.is_empty() {
        let t = cfg.line_over_floor_db;
        let mut evidence = Vec::new();
        let mut names = Vec::new();
        for &i in &kept {
            let c = &cands[i];
            names.push(format!("{} ({} {:.1} dB)", c.fault, c.label, c.key));
            evidence.extend(c.rows.iter().map(|r| Evidence {
                signature: format!("[{}] {}", c.label, r.signature),
                ..r.clone()
            }));
        }
        let c = &cands[kept[0]];
        evidence.push(Evidence {
            signature: format!(
                "type uncertain: no series found on all 3 of its lines; candidates {}",
                names.join(", ")
            ),
            channel: Some(c.channel.clone()),
            measured: c.found.iter().filter(|x| !x.2).count() as f64,
            comparison: ">=".into(),
            threshold: 3.0,
            pass: false,
            weight: 0.0,
            required: false,
        });
        out.push(Finding {
            location: inp.location.clone(),
            shaft: inp.shaft.clone(),
            fault: "bearing_defect".into(),
            severity: None,
            severity_index: None,
            score: 0.0,
            confidence: (0.5 + (c.key - t) / 20.0).clamp(0.0, 1.0) * 0.5,
            evidence,
            note: Some(format!(
                "bearing defect, type uncertain: no series has all 3 of its lines (candidates {})",
                names.join(", ")
            )),
        });
        return out;
    }
    for i in complete {
        let c = &cands[i];
        let (got, total) = c
            .rows
            .iter()
            .filter(|r| r.measured.is_finite())
            .fold((0.0, 0.0), |(g, t), r| {
                (g + if r.pass { r.weight } else { 0.0 }, t + r.weight)
            });
        out.push(Finding {
            location: inp.location.clone(),
            shaft: inp.shaft.clone(),
            fault: c.fault.into(),
            severity: None,
            severity_index: None,
            score: if total > 0.0 { got / total } else { 0.0 },
            confidence: (0.5 + (c.key - t) / 20.0).clamp(0.0, 1.0),
            evidence: c.rows.clone(),
            note: None,
        });
    }
    out
}

/// The evidence rows of one type on one channel and whether it stands on
/// its own (before the arbitration between types).
fn candidate(
    s: &SeriesLines,
    name: &str,
    env: &EnvelopeAnalysis,
    cfg: &BearingConfig,
) -> Candidate {
    let t = cfg.line_over_floor_db;
    let label = s.label;
    let mut rows = Vec::new();
    for (h, l) in s.lines.iter().enumerate() {
        rows.push(row(
            format!(
                "envelope {} ({:.1} Hz, found {:.1} Hz{}) over local floor, dB",
                s.line_label(h),
                l.expected_hz,
                l.found_hz,
                if h == 0 {
                    format!(", slip window +-{:.0} %", 100.0 * cfg.slip_tolerance)
                } else {
                    format!(", at {}x the fundamental found", h + 1)
                }
            ),
            name,
            l.over_floor_db,
            t,
            if h == 0 { 2.0 } else { 1.0 },
            h == 0,
        ));
    }
    let found = s.lines.iter().filter(|l| l.found(t)).count();
    rows.push(row(
        format!(
            "lines of the {label} series found (of 3){}",
            s.not_measured
                .as_ref()
                .map(|n| format!("; not measured: {n}"))
                .unwrap_or_default()
        ),
        name,
        if s.not_measured.is_some() {
            f64::NAN
        } else {
            found as f64
        },
        cfg.min_harmonics as f64,
        0.0,
        true,
    ));
    if !s.sideband_label.is_empty() {
        let n = s.sidebands.iter().filter(|(_, l)| l.found(t)).count();
        let list: Vec<String> = s
            .sidebands
            .iter()
            .map(|(lab, l)| format!("{lab} {:.1} Hz {:.1} dB", l.found_hz, l.over_floor_db))
            .collect();
        // Required: the modulation the kinematics impose (Randall &
        // Antoni 2011, sec. 2.2: the inner race defect passes the load zone
        // once a revolution, a faulty element once a cage revolution).
        let required = true;
        rows.push(row(
            format!(
                "sidebands +-{} around the {label} lines found over {t} dB (of {}; {})",
                s.sideband_label,
                s.sidebands.len(),
                list.join(", ")
            ),
            name,
            if s.sidebands.iter().all(|(_, l)| l.over_floor_db.is_nan()) {
                f64::NAN
            } else {
                n as f64
            },
            1.0,
            0.5,
            required,
        ));
    }
    rows.push(Evidence {
        signature: format!(
            "spectral kurtosis of the demodulation band {:.0}-{:.0} Hz (STFT window {}; 0 for \
             Gaussian noise)",
            env.band_hz.0, env.band_hz.1, env.sk_window
        ),
        channel: Some(name.to_string()),
        measured: env.sk,
        comparison: ">=".into(),
        threshold: 0.0,
        pass: env.sk > 0.0,
        weight: 0.0,
        required: false,
    });
    rows.push(Evidence {
        signature: format!(
            "kurtosis (excess) of the band-passed signal {:.0}-{:.0} Hz",
            env.band_hz.0, env.band_hz.1
        ),
        channel: Some(name.to_string()),
        measured: env.band_kurtosis,
        comparison: ">=".into(),
        threshold: 0.0,
        pass: env.band_kurtosis > 0.0,
        weight: 0.0,
        required: false,
    });
    let declared = rows
        .iter()
        .all(|r| !r.required || (r.pass && r.measured.is_finite()));
    let key = s.lines[0].over_floor_db;
    let key = if key.is_finite() {
        key
    } else {
        f64::NEG_INFINITY
    };
    let mut found_lines: Vec<(String, f64, bool)> = s
        .lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.found(t))
        .map(|(h, l)| (s.line_label(h), l.found_hz, false))
        .collect();
    found_lines.extend(
        s.sidebands
            .iter()
            .filter(|(_, l)| l.found(t))
            .map(|(lab, l)| (lab.clone(), l.found_hz, true)),
    );
    Candidate {
        fault: s.fault,
        complete: found == 3,
        label,
        sb_label: s.sideband_label,
        key,
        f1: s.lines[0].found_hz,
        rows,
        declared,
        found: found_lines,
        channel: name.to_string(),
        df: s.df,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CWRU drive-end SKF 6205-2RS JEM: 9 balls, 0.3126 in ball, 1.537 in
    /// pitch diameter, 0 deg (Bearing Data Center tables).
    #[test]
    fn cwru_6205_orders() {
        let inch = 0.0254;
        let o = DefectOrders::from_geometry(9, 0.3126 * inch, 1.537 * inch, 0.0);
        assert!((o.bpfo - 3.5848).abs() < 5e-4, "{o:?}");
        assert!((o.bpfi - 5.4152).abs() < 5e-4, "{o:?}");
        assert!((o.bsf - 2.3567).abs() < 5e-4, "{o:?}");
        assert!((2.0 * o.bsf - 4.7135).abs() < 1e-3, "CWRU's 2 BSF: {o:?}");
        assert!((o.ftf - 0.3983).abs() < 5e-4, "{o:?}");
        // The mapping example's metres give the same orders.
        let m = DefectOrders::from_geometry(9, 0.00794, 0.03904, 0.0);
        assert!((m.bpfo - o.bpfo).abs() < 1e-3 && (m.bsf - o.bsf).abs() < 1e-3);
    }

    #[test]
    fn line_over_floor_finds_a_slipped_line() {
        let df = 0.5;
        let mut s: Vec<f64> = (0..1000)
            .map(|i| 1.0 + 0.1 * ((i * 7919) % 13) as f64 / 13.0)
            .collect();
        s[(101.5_f64 / df) as usize] = 10.0; // 1.5 % above 100 Hz
        let cfg = BearingConfig::default();
        let l = line_over_floor(&s, df, 100.0, &cfg);
        assert!((l.found_hz - 101.5).abs() < 0.1 * df, "{l:?}");
        assert!(
            (l.over_floor_db - 20.0 * (10.0_f64 / 1.05).log10()).abs() < 0.5,
            "{l:?}"
        );
    }
}
