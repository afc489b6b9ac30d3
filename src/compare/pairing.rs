//! Which channel of log A is compared with which channel of log B.
//!
//! Rules, applied in this order to the channels the analyzer reports
//! (proximity probes and accelerometers): `--pair A=B` as given; then the
//! sensor location both logs' `daq` metadata carry (node, pedestal or
//! measuring plane, plus direction angle and sensor kind; then the same
//! location and angle with different kinds); then equal channel names. A
//! location or name pairs only when it is unique on both sides. Whatever is
//! left is listed as unpaired.

use crate::recording::Recording;
use crate::report::Report;
use serde_json::Value;
use std::collections::BTreeMap;

/// Location metadata of one channel (from the `daq` `channels` list).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SensorMeta {
    /// `proximity`, `accelerometer`, ... (empty when unknown).
    pub kind: String,
    /// `node 13`, `pedestal inner_roller_pedestal`, `plane P1`, or None.
    pub location: Option<String>,
    /// Direction, deg from +X toward +Y.
    pub angle_deg: Option<f64>,
    /// Anti-alias corner, Hz, parsed from the `filter` description
    /// (`corner X Hz`, or `flat to 0.45 fs` for the delta-sigma filter).
    pub anti_alias_hz: Option<f64>,
}

/// Reads every channel's [`SensorMeta`] from `rec`'s `daq` metadata.
pub fn sensor_meta(rec: &Recording) -> BTreeMap<String, SensorMeta> {
    let mut out = BTreeMap::new();
    let Some(text) = rec.metadata.get("daq").and_then(|d| d.get("channels")) else {
        return out;
    };
    let Ok(Value::Array(list)) = serde_json::from_str::<Value>(text) else {
        return out;
    };
    for c in list {
        let Some(name) = c.get("name").and_then(Value::as_str) else {
            continue;
        };
        let location = if let Some(n) = c.get("node").and_then(Value::as_i64) {
            Some(format!("node {n}"))
        } else if let Some(p) = c.get("pedestal").and_then(Value::as_str) {
            Some(format!("pedestal {p}"))
        } else {
            c.get("plane").and_then(|p| match p {
                Value::String(s) => Some(format!("plane {s}")),
                Value::Number(n) => Some(format!("plane {n}")),
                _ => None,
            })
        };
        let fs = c.get("sample_rate").and_then(Value::as_f64);
        let anti_alias_hz = c
            .get("filter")
            .and_then(Value::as_str)
            .and_then(|f| corner_of(f, fs));
        out.insert(
            name.to_string(),
            SensorMeta {
                kind: c
                    .get("kind")
                    .and_then(Value::as_str)
                    .unwrap_or_default()
                    .to_string(),
                location,
                angle_deg: c.get("angle_deg").and_then(Value::as_f64),
                anti_alias_hz,
            },
        );
    }
    out
}

/// The anti-alias corner named in a filter description.
fn corner_of(filter: &str, fs: Option<f64>) -> Option<f64> {
    if let Some(rest) = filter.split("corner ").nth(1) {
        let num = rest.split_whitespace().next()?;
        return num.parse::<f64>().ok().filter(|v| *v > 0.0);
    }
    if filter.contains("flat to 0.45 fs") {
        return fs.map(|f| 0.45 * f);
    }
    None
}

/// How a pair was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairedBy {
    /// `--pair A=B`.
    Explicit,
    /// Same location, angle and sensor kind.
    Location,
    /// Same location and angle, different sensor kinds.
    LocationOtherKind,
    /// Equal channel names.
    Name,
}

impl PairedBy {
    /// The name used in the report.
    pub fn name(self) -> &'static str {
        match self {
            PairedBy::Explicit => "--pair",
            PairedBy::Location => "location",
            PairedBy::LocationOtherKind => "location (different sensor kind)",
            PairedBy::Name => "name",
        }
    }
}

/// The pairs and what was left.
#[derive(Debug, Clone, Default)]
pub struct Pairing {
    /// (channel of A, channel of B, rule).
    pub pairs: Vec<(String, String, PairedBy)>,
    pub unpaired_a: Vec<String>,
    pub unpaired_b: Vec<String>,
}

/// Checks that `name` is an analysed channel of `report` (of `rec`).
fn check_channel(name: &str, rec: &Recording, report: &Report, which: &str) -> Result<(), String> {
    if report.channels.iter().any(|c| c.name == name) {
        return Ok(());
    }
    let file = rec.path.display();
    let analysed: Vec<&str> = report.channels.iter().map(|c| c.name.as_str()).collect();
    if rec.waveforms.iter().any(|w| w.name == name) {
        Err(format!(
            "--pair: {which} {file}: channel `{name}` is not a vibration channel (proximity or accelerometer); compared channels: {}",
            analysed.join(", ")
        ))
    } else {
        Err(format!(
            "--pair: {which} {file}: no channel `{name}` (compared channels: {})",
            analysed.join(", ")
        ))
    }
}

/// Pairs the analysed channels of `ra` (from `a`) with those of `rb`.
/// `explicit` are the `--pair` entries; a name that is not an analysed
/// channel of its log, or a channel named twice, is an error.
pub fn pair_channels(
    a: &Recording,
    ra: &Report,
    b: &Recording,
    rb: &Report,
    explicit: &[(String, String)],
) -> Result<Pairing, String> {
    let ma = sensor_meta(a);
    let mb = sensor_meta(b);
    let mut left_a: Vec<String> = ra.channels.iter().map(|c| c.name.clone()).collect();
    let mut left_b: Vec<String> = rb.channels.iter().map(|c| c.name.clone()).collect();
    let mut pairs = Vec::new();
    for (x, y) in explicit {
        check_channel(x, a, ra, "log A")?;
        check_channel(y, b, rb, "log B")?;
        let (Some(i), Some(j)) = (
            left_a.iter().position(|n| n == x),
            left_b.iter().position(|n| n == y),
        ) else {
            return Err(format!(
                "--pair {x}={y}: a channel is named in more than one --pair"
            ));
        };
        left_a.remove(i);
        left_b.remove(j);
        pairs.push((x.clone(), y.clone(), PairedBy::Explicit));
    }
    // Location keys: with the kind, then without it.
    type Key = fn(&SensorMeta) -> Option<String>;
    let with_kind: Key = |m| {
        let loc = m.location.as_ref()?;
        Some(format!(
            "{loc}|{}|{}",
            m.angle_deg
                .map(|a| a.rem_euclid(360.0).round() as i64 % 360)
                .unwrap_or(-1),
            m.kind
        ))
    };
    let without_kind: Key = |m| {
        let loc = m.location.as_ref()?;
        Some(format!(
            "{loc}|{}",
            m.angle_deg
                .map(|a| a.rem_euclid(360.0).round() as i64 % 360)
                .unwrap_or(-1)
        ))
    };
    for (key, rule) in [
        (with_kind, PairedBy::Location),
        (without_kind, PairedBy::LocationOtherKind),
    ] {
        let keys_a: Vec<Option<String>> = left_a.iter().map(|n| ma.get(n).and_then(key)).collect();
        let keys_b: Vec<Option<String>> = left_b.iter().map(|n| mb.get(n).and_then(key)).collect();
        let mut take = Vec::new();
        for (i, ka) in keys_a.iter().enumerate() {
            let Some(ka) = ka else { continue };
            let in_a = keys_a.iter().filter(|k| k.as_ref() == Some(ka)).count();
            let hits: Vec<usize> = keys_b
                .iter()
                .enumerate()
                .filter(|(_, k)| k.as_ref() == Some(ka))
                .map(|(j, _)| j)
                .collect();
            if in_a == 1 && hits.len() == 1 {
                take.push((i, hits[0]));
            }
        }
        remove_pairs(&mut left_a, &mut left_b, take, rule, &mut pairs);
    }
    let take: Vec<(usize, usize)> = left_a
        .iter()
        .enumerate()
        .filter_map(|(i, n)| left_b.iter().position(|m| m == n).map(|j| (i, j)))
        .collect();
    remove_pairs(&mut left_a, &mut left_b, take, PairedBy::Name, &mut pairs);
    Ok(Pairing {
        pairs,
        unpaired_a: left_a,
        unpaired_b: left_b,
    })
}

fn remove_pairs(
    left_a: &mut Vec<String>,
    left_b: &mut Vec<String>,
    take: Vec<(usize, usize)>,
    rule: PairedBy,
    pairs: &mut Vec<(String, String, PairedBy)>,
) {
    let mut ia: Vec<usize> = take.iter().map(|t| t.0).collect();
    let mut ib: Vec<usize> = take.iter().map(|t| t.1).collect();
    for (i, j) in &take {
        pairs.push((left_a[*i].clone(), left_b[*j].clone(), rule));
    }
    ia.sort_unstable();
    ib.sort_unstable();
    for i in ia.into_iter().rev() {
        left_a.remove(i);
    }
    for j in ib.into_iter().rev() {
        left_b.remove(j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners() {
        assert_eq!(
            corner_of(
                "AC 0.5 Hz; Butterworth order 4, corner 2560 Hz (2 sections)",
                None
            ),
            Some(2560.0)
        );
        assert_eq!(
            corner_of("ideal delta-sigma: ..., flat to 0.45 fs, ...", Some(1000.0)),
            Some(450.0)
        );
        assert_eq!(corner_of("none", Some(1000.0)), None);
    }
}
