//! The mapping file (TOML): how the columns or channels of a recording
//! become rotordaq channels. Every key is documented in `docs/import.md`;
//! an unknown key is an error naming the file, the line and the key.
//!
//! ```toml
//! [source]
//! sample_rate_hz = 25000.0     # when the file gives none
//! [rig]
//! name = "Brito et al. 2023 test bench"
//! [run]
//! case = "healthy"
//! [speeds]                     # rpm per shaft, when no keyphasor/tach
//! inner = 1300.0
//! [[channel]]
//! source = "sensor_1"          # column header, `ch0`, variable name
//! name = "acc1_h"
//! kind = "accelerometer"
//! unit = "g"
//! sensitivity = 1.0            # file units per engineering unit
//! plane = "bearing_1"
//! angle_deg = 0.0
//! [[bearing]]                  # rolling-element bearing at a plane
//! plane = "drive_end"          # or node = 13
//! rolling_elements = 9
//! element_diameter_m = 0.00794
//! pitch_diameter_m = 0.03904
//! contact_angle_deg = 0.0      # or the orders bpfo, bpfi, bsf, ftf
//! ```

use super::Layout;
use super::source::ImportError;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// What a channel measures.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// Eddy-current displacement probe.
    Proximity,
    /// Accelerometer.
    Accelerometer,
    /// Velocity pickup.
    Velocity,
    /// Once-per-revolution pulse (notch or reflective tape); its pulses
    /// become keyphasor events.
    Keyphasor,
    /// N-pulses-per-revolution tachometer; every `pulses_per_rev` pulses
    /// make one keyphasor event.
    Tachometer,
    /// Anything else (recorded, not analysed).
    #[default]
    Generic,
}

impl Kind {
    /// Lower-case name, as in the sensor table of simulated logs.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Proximity => "proximity",
            Kind::Accelerometer => "accelerometer",
            Kind::Velocity => "velocity",
            Kind::Keyphasor => "keyphasor",
            Kind::Tachometer => "tachometer",
            Kind::Generic => "generic",
        }
    }
    /// The kind `import --kind NAME` gives every channel no `[[channel]]`
    /// names: `proximity`, `accelerometer`, `velocity` or `generic`.
    /// Pulse channels need a mapping (shaft, threshold, pulses per rev).
    pub fn for_all(name: &str) -> Result<Kind, String> {
        match name {
            "proximity" => Ok(Kind::Proximity),
            "accelerometer" => Ok(Kind::Accelerometer),
            "velocity" => Ok(Kind::Velocity),
            "generic" => Ok(Kind::Generic),
            "keyphasor" | "tachometer" => Err(format!(
                "--kind {name}: a {name} channel needs its shaft and pulse threshold, so it needs a \
                 mapping (`[[channel]] kind = \"{name}\"`, docs/import.md)"
            )),
            o => Err(format!(
                "--kind {o}: expected proximity, accelerometer, velocity or generic"
            )),
        }
    }

    /// Keyphasor or tachometer.
    pub fn is_pulse(self) -> bool {
        matches!(self, Kind::Keyphasor | Kind::Tachometer)
    }
}

/// `[source]`: reader settings the file may not state.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceMap {
    /// `csv`, `wav`, `npy`, `npz`, `mat`, `tdms` (default: the extension).
    pub format: Option<String>,
    /// Samples per second of every channel, Hz (overrides the file).
    pub sample_rate_hz: Option<f64>,
    /// CSV: the time column's header, or `"none"`.
    pub time_column: Option<String>,
    /// CSV: `","`, `";"`, `"\t"`, `"|"` or `" "` (default: detected).
    pub delimiter: Option<String>,
    /// CSV: `"."` or `","` (default: detected).
    pub decimal: Option<String>,
    /// .npy/.npz/.mat 2-D arrays: `auto`, `rows_are_samples`,
    /// `rows_are_channels`.
    #[serde(default)]
    pub layout: Layout,
    /// .npz/.mat: only these variables.
    pub variables: Option<Vec<String>>,
    /// Device name in the topics `/daq/<device>/<channel>` (default
    /// `import`).
    pub device: Option<String>,
}

/// `[rig]`: what is known of the machine.
#[derive(Clone, Debug, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct RigMap {
    pub name: Option<String>,
    pub description: Option<String>,
}

/// `[run]`: what is known of the run.
#[derive(Clone, Debug, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct RunMap {
    /// Short case name (default: the input's file stem).
    pub case: Option<String>,
    pub description: Option<String>,
    /// E.g. `normal`, `unbalance`, `loose` (default `unknown`).
    pub fault_state: Option<String>,
    /// Start of the recording as text (ISO 8601), if known.
    pub start_time: Option<String>,
}

/// `[[channel]]`: one channel.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelMap {
    /// Channel in the file: CSV column header (without its unit), WAV
    /// `ch0`.., array/variable name (`name[k]` for a column of a 2-D
    /// array), TDMS `group/channel`.
    pub source: Spanned<String>,
    /// Name in the log (default: `source`).
    pub name: Option<String>,
    #[serde(default)]
    pub kind: Kind,
    /// Engineering unit (default: the file's, else `unknown`).
    pub unit: Option<String>,
    /// File units per engineering unit, e.g. 0.1 for a 100 mV/g
    /// accelerometer logged in V and mapped to `g` (default 1).
    pub sensitivity: Option<f64>,
    /// File value at zero measurand, e.g. a probe's gap voltage (default 0):
    /// engineering value = (file value - bias) / sensitivity.
    pub bias: Option<f64>,
    /// Shaft (keyphasor, tachometer, or the shaft a probe looks at).
    pub shaft: Option<String>,
    /// Rotor node of the measuring plane.
    pub node: Option<u32>,
    /// Measuring plane or pedestal name (the sensor table's `pedestal`).
    pub plane: Option<String>,
    /// Sensor direction in the XY plane, deg from +X toward +Y (default 0).
    pub angle_deg: Option<f64>,
    /// Tachometer: pulses per revolution (keyphasor: 1).
    pub pulses_per_rev: Option<u32>,
    /// Keyphasor/tachometer: pulse threshold in file units (default:
    /// midway between the channel's minimum and maximum).
    pub threshold: Option<f64>,
    /// This channel's sample rate, Hz (overrides `[source]` and the file).
    pub sample_rate_hz: Option<f64>,
}

/// `[[bearing]]`: a rolling-element bearing at a measuring plane, by its
/// geometry or by its defect orders (of the shaft speed).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BearingMap {
    /// Measuring plane (a channel's `plane`) at the bearing's housing.
    pub plane: Option<Spanned<String>>,
    /// Or the rotor node there (a channel's `node`).
    pub node: Option<Spanned<u32>>,
    pub rolling_elements: Option<Spanned<i64>>,
    pub element_diameter_m: Option<Spanned<f64>>,
    pub pitch_diameter_m: Option<Spanned<f64>>,
    /// Default 0.
    pub contact_angle_deg: Option<Spanned<f64>>,
    pub bpfo: Option<Spanned<f64>>,
    pub bpfi: Option<Spanned<f64>>,
    /// Ball spin frequency (not 2 BSF).
    pub bsf: Option<Spanned<f64>>,
    pub ftf: Option<Spanned<f64>>,
}

/// What to do with channels of the file that no `[[channel]]` names.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Unmapped {
    /// Import them as generic sensors, with a warning.
    #[default]
    Import,
    /// Leave them out.
    Skip,
}

/// A parsed mapping file.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mapping {
    #[serde(default)]
    pub source: SourceMap,
    #[serde(default)]
    pub rig: RigMap,
    #[serde(default)]
    pub run: RunMap,
    /// Shaft speeds, rpm, for logs without keyphasor or tachometer.
    #[serde(default)]
    pub speeds: BTreeMap<String, f64>,
    /// Channels no `[[channel]]` names: `import` (default) or `skip`.
    #[serde(default)]
    pub unmapped: Unmapped,
    #[serde(default, rename = "channel")]
    pub channels: Vec<ChannelMap>,
    /// Rolling-element bearings at measuring planes.
    #[serde(default, rename = "bearing")]
    pub bearings: Vec<BearingMap>,
    /// The file and its text (for messages and the attachment).
    #[serde(skip)]
    pub path: PathBuf,
    #[serde(skip)]
    pub text: String,
}

fn line_of(text: &str, pos: usize) -> usize {
    text.as_bytes()[..pos.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

impl Mapping {
    /// Reads and checks a mapping file.
    pub fn from_file(path: &Path) -> Result<Mapping, ImportError> {
        let text = std::fs::read_to_string(path).map_err(|source| ImportError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses and checks mapping text; `path` names it in messages.
    pub fn parse(text: &str, path: &Path) -> Result<Mapping, ImportError> {
        let mut m: Mapping = toml::from_str(text).map_err(|e| ImportError::Format {
            path: path.to_path_buf(),
            at: match e.span() {
                Some(s) => format!("line {}", line_of(text, s.start)),
                None => "mapping".into(),
            },
            message: e.message().trim_end().to_string(),
        })?;
        m.path = path.to_path_buf();
        m.text = text.to_string();
        m.check()?;
        Ok(m)
    }

    /// An error at the line of channel `i` (its `source` key).
    pub fn channel_error(&self, i: usize, key: &str, message: String) -> ImportError {
        let line = self
            .channels
            .get(i)
            .map(|c| line_of(&self.text, c.source.span().start))
            .unwrap_or(0);
        ImportError::Format {
            path: self.path.clone(),
            at: format!("line {line}"),
            message: format!("key `channel[{i}].{key}`: {message}"),
        }
    }

    fn key_error(&self, key: &str, message: String) -> ImportError {
        let needle = key.rsplit('.').next().unwrap_or(key);
        let line = self
            .text
            .lines()
            .position(|l| l.trim_start().starts_with(needle))
            .map(|i| i + 1);
        ImportError::Format {
            path: self.path.clone(),
            at: line
                .map(|l| format!("line {l}"))
                .unwrap_or_else(|| "mapping".into()),
            message: format!("key `{key}`: {message}"),
        }
    }

    fn at_span(&self, span: std::ops::Range<usize>, key: String, message: String) -> ImportError {
        ImportError::Format {
            path: self.path.clone(),
            at: format!("line {}", line_of(&self.text, span.start)),
            message: format!("key `{key}`: {message}"),
        }
    }

    /// The bearings with their defect orders (checked by [`Mapping::parse`]).
    pub fn bearing_infos(&self) -> Result<Vec<crate::diagnosis::BearingInfo>, ImportError> {
        let mut out = Vec::new();
        for (i, b) in self.bearings.iter().enumerate() {
            let k = |name: &str| format!("bearing[{i}].{name}");
            let head = b
                .plane
                .as_ref()
                .map(|p| p.span())
                .or_else(|| b.node.as_ref().map(|n| n.span()));
            let Some(head) = head else {
                let line = self
                    .text
                    .lines()
                    .enumerate()
                    .filter(|(_, l)| l.trim_start().starts_with("[[bearing]]"))
                    .nth(i)
                    .map(|(n, _)| n + 1)
                    .unwrap_or(0);
                return Err(ImportError::Format {
                    path: self.path.clone(),
                    at: format!("line {line}"),
                    message: format!(
                        "key `{}`: a [[bearing]] needs `plane` (a channel's plane) or `node`",
                        k("plane")
                    ),
                });
            };
            if let Some(p) = &b.plane
                && p.get_ref().is_empty()
            {
                return Err(self.at_span(p.span(), k("plane"), "expected a plane name".into()));
            }
            let positive =
                |v: &Option<Spanned<f64>>, name: &str| -> Result<Option<f64>, ImportError> {
                    match v {
                        None => Ok(None),
                        Some(x) if *x.get_ref() > 0.0 && x.get_ref().is_finite() => {
                            Ok(Some(*x.get_ref()))
                        }
                        Some(x) => Err(self.at_span(
                            x.span(),
                            k(name),
                            format!("{}: expected a positive number", x.get_ref()),
                        )),
                    }
                };
            let d = positive(&b.element_diameter_m, "element_diameter_m")?;
            let pd = positive(&b.pitch_diameter_m, "pitch_diameter_m")?;
            let orders = [
                ("bpfo", positive(&b.bpfo, "bpfo")?),
                ("bpfi", positive(&b.bpfi, "bpfi")?),
                ("bsf", positive(&b.bsf, "bsf")?),
                ("ftf", positive(&b.ftf, "ftf")?),
            ];
            let n = match &b.rolling_elements {
                None => None,
                Some(x) if (1..=1000).contains(x.get_ref()) => Some(*x.get_ref() as u32),
                Some(x) => {
                    return Err(self.at_span(
                        x.span(),
                        k("rolling_elements"),
                        format!(
                            "{}: expected a number of rolling elements (1 or more)",
                            x.get_ref()
                        ),
                    ));
                }
            };
            let angle = match &b.contact_angle_deg {
                None => 0.0,
                Some(a) if (0.0..90.0).contains(a.get_ref()) => *a.get_ref(),
                Some(a) => {
                    return Err(self.at_span(
                        a.span(),
                        k("contact_angle_deg"),
                        format!("{}: expected an angle in [0, 90) degrees", a.get_ref()),
                    ));
                }
            };
            let any_geom =
                n.is_some() || d.is_some() || pd.is_some() || b.contact_angle_deg.is_some();
            let any_orders = orders.iter().any(|(_, v)| v.is_some());
            let o = if any_geom && any_orders {
                return Err(self.at_span(
                    head,
                    k("bpfo"),
                    "give either the geometry (rolling_elements, element_diameter_m, \
                     pitch_diameter_m, contact_angle_deg) or the orders (bpfo, bpfi, bsf, ftf), not both"
                        .into(),
                ));
            } else if any_orders {
                if let Some((name, _)) = orders.iter().find(|(_, v)| v.is_none()) {
                    return Err(self.at_span(
                        head,
                        k(name),
                        "missing: orders are given as all four of bpfo, bpfi, bsf, ftf".into(),
                    ));
                }
                crate::diagnosis::DefectOrders {
                    bpfo: orders[0].1.unwrap(),
                    bpfi: orders[1].1.unwrap(),
                    bsf: orders[2].1.unwrap(),
                    ftf: orders[3].1.unwrap(),
                }
            } else {
                let miss = [
                    ("rolling_elements", n.is_none()),
                    ("element_diameter_m", d.is_none()),
                    ("pitch_diameter_m", pd.is_none()),
                ];
                if let Some((name, _)) = miss.iter().find(|(_, m)| *m) {
                    return Err(self.at_span(
                        head,
                        k(name),
                        "missing: a [[bearing]] needs its geometry (rolling_elements, \
                         element_diameter_m, pitch_diameter_m, contact_angle_deg) or its \
                         defect orders (bpfo, bpfi, bsf, ftf)"
                            .into(),
                    ));
                }
                let (d, pd) = (d.unwrap(), pd.unwrap());
                if d >= pd {
                    let s = b.element_diameter_m.as_ref().unwrap().span();
                    return Err(self.at_span(
                        s,
                        k("element_diameter_m"),
                        format!("{d} m: must be smaller than pitch_diameter_m ({pd} m)"),
                    ));
                }
                crate::diagnosis::DefectOrders::from_geometry(n.unwrap(), d, pd, angle)
            };
            out.push(crate::diagnosis::BearingInfo {
                plane: b.plane.as_ref().map(|p| p.get_ref().clone()),
                node: b.node.as_ref().map(|x| *x.get_ref()),
                rolling_elements: n,
                element_diameter_m: d,
                pitch_diameter_m: pd,
                contact_angle_deg: any_geom.then_some(angle),
                orders: o,
            });
        }
        Ok(out)
    }

    fn check(&self) -> Result<(), ImportError> {
        self.bearing_infos()?;
        let positive = |x: f64| x > 0.0 && x.is_finite();
        if let Some(r) = self.source.sample_rate_hz
            && !positive(r)
        {
            return Err(self.key_error(
                "source.sample_rate_hz",
                format!("{r}: expected a positive number of Hz"),
            ));
        }
        for (k, v) in [
            ("delimiter", &self.source.delimiter),
            ("decimal", &self.source.decimal),
        ] {
            if let Some(d) = v
                && (d.len() != 1 || (k == "decimal" && d != "." && d != ","))
            {
                return Err(self.key_error(
                    &format!("source.{k}"),
                    format!(
                        "`{d}`: expected {}",
                        if k == "decimal" {
                            "\".\" or \",\""
                        } else {
                            "one character such as \",\", \";\" or \"\\t\""
                        }
                    ),
                ));
            }
        }
        if let Some(d) = &self.source.device
            && let Err(e) = crate::fsutil::check_safe_name(d)
        {
            return Err(self.key_error(
                "source.device",
                format!("{e} (it names the topics /daq/DEVICE/...)"),
            ));
        }
        for (shaft, rpm) in &self.speeds {
            if !positive(*rpm) {
                return Err(self.key_error(
                    &format!("speeds.{shaft}"),
                    format!("{rpm}: expected a positive speed in rpm"),
                ));
            }
        }
        let mut names = BTreeMap::new();
        for (i, c) in self.channels.iter().enumerate() {
            let name = c.name.clone().unwrap_or_else(|| c.source.get_ref().clone());
            if name.is_empty() || name.contains('/') {
                return Err(self.channel_error(
                    i,
                    "name",
                    format!("`{name}`: expected a non-empty name without `/`"),
                ));
            }
            if let Some(j) = names.insert(name.clone(), i) {
                return Err(self.channel_error(
                    i,
                    "name",
                    format!("`{name}` is already the name of channel[{j}]"),
                ));
            }
            if let Some(s) = c.sensitivity
                && !(s != 0.0 && s.is_finite())
            {
                return Err(self.channel_error(
                    i,
                    "sensitivity",
                    format!("{s}: expected a non-zero number (file units per engineering unit)"),
                ));
            }
            if let Some(b) = c.bias
                && !b.is_finite()
            {
                return Err(self.channel_error(i, "bias", format!("{b}: expected a number")));
            }
            if let Some(r) = c.sample_rate_hz
                && !positive(r)
            {
                return Err(self.channel_error(
                    i,
                    "sample_rate_hz",
                    format!("{r}: expected a positive number of Hz"),
                ));
            }
            if c.kind.is_pulse() && c.shaft.is_none() {
                return Err(self.channel_error(
                    i,
                    "shaft",
                    format!("a {} channel needs the shaft it measures", c.kind.name()),
                ));
            }
            if c.pulses_per_rev == Some(0) {
                return Err(self.channel_error(
                    i,
                    "pulses_per_rev",
                    "0: expected at least 1".into(),
                ));
            }
            if c.pulses_per_rev.is_some_and(|p| p != 1) && c.kind == Kind::Keyphasor {
                return Err(self.channel_error(
                    i,
                    "pulses_per_rev",
                    "a keyphasor gives 1 pulse per revolution; use kind = \"tachometer\"".into(),
                ));
            }
        }
        Ok(())
    }

    /// Reader settings from `[source]`.
    pub fn open_options(&self) -> super::OpenOptions {
        let byte = |s: &Option<String>| {
            s.as_deref().map(|d| match d {
                "\\t" => b'\t',
                d => d.as_bytes()[0],
            })
        };
        let mut variables = self.source.variables.clone();
        if variables.is_none() && self.unmapped == Unmapped::Skip && !self.channels.is_empty() {
            // only what the channels name (variable part of `name[k]`)
            let mut v: Vec<String> = self
                .channels
                .iter()
                .map(|c| {
                    let s = c.source.get_ref();
                    match s.find('[') {
                        Some(i) if s.ends_with(']') => s[..i].to_string(),
                        _ => s.clone(),
                    }
                })
                .collect();
            v.dedup();
            variables = Some(v);
        }
        super::OpenOptions {
            delimiter: byte(&self.source.delimiter),
            decimal: byte(&self.source.decimal),
            time_column: self.source.time_column.clone(),
            layout: self.source.layout,
            variables,
        }
    }
}
