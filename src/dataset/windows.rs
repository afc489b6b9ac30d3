//! Fixed-length waveform windows of every run, with ground-truth labels
//! per window (`dataset --windows LENGTH_S[,HOP_S]`).
//!
//! Per ok run, from its MCAP: `windows/ID.npy`, a float32 array of shape
//! (windows, channels, samples) in the channels' engineering units (C
//! order, NumPy format 1.0), and `windows/ID.json` (channel names, units,
//! rate, and per window its time span and labels). At the end
//! `windows.parquet` indexes every window of the dataset with its labels.
//!
//! Labels of window [t0, t1) from the run's ground truth:
//! - `lifted_fraction`: share of the `/truth/contacts` samples in it at
//!   which an edge of the pedestal was off its seat (regime not `contact`);
//! - `max_lift_m`: largest edge lift among them, m;
//! - `impacts_rebound`, `impacts_seating`: `/truth/impacts` events in it
//!   with restitution > 0, and arrivals without rebound (restitution 0).

use super::manifest::{Row, write_atomic};
use super::table::{Column, Values, write_parquet};
use crate::recording::Recording;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Window length and hop, s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindowSpec {
    /// Length, s (> 0).
    pub length: f64,
    /// Hop between window starts, s (> 0; default the length).
    pub hop: f64,
}

impl WindowSpec {
    /// Parses `LENGTH_S[,HOP_S]`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut it = text.split(',');
        let num = |s: Option<&str>, what: &str| -> Result<Option<f64>, String> {
            match s.map(str::trim) {
                None => Ok(None),
                Some(s) => match s.parse::<f64>() {
                    Ok(x) if x.is_finite() && x > 0.0 => Ok(Some(x)),
                    _ => Err(format!(
                        "--windows {text}: {what} `{s}`; expected LENGTH_S[,HOP_S], seconds > 0 (e.g. 0.1 or 0.1,0.05)"
                    )),
                },
            }
        };
        let length = num(it.next(), "length")?.ok_or("--windows: empty")?;
        let hop = num(it.next(), "hop")?.unwrap_or(length);
        if it.next().is_some() {
            return Err(format!(
                "--windows {text}: expected LENGTH_S[,HOP_S] (at most one comma)"
            ));
        }
        Ok(Self { length, hop })
    }
}

/// Labels of one window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowLabels {
    /// Start and end, s.
    pub t_start_s: f64,
    /// See `t_start_s`.
    pub t_end_s: f64,
    /// Share of truth samples with an edge off its seat.
    pub lifted_fraction: Option<f64>,
    /// Largest edge lift, m.
    pub max_lift_m: Option<f64>,
    /// Impacts with rebound.
    pub impacts_rebound: u64,
    /// Arrivals without rebound.
    pub impacts_seating: u64,
}

/// Sidecar `windows/ID.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowFile {
    /// Run id.
    pub run_id: String,
    /// Length and hop, s.
    pub length_s: f64,
    /// See `length_s`.
    pub hop_s: f64,
    /// Samples per window.
    pub samples: usize,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Channels, in array order.
    pub channels: Vec<String>,
    /// Their units.
    pub units: Vec<String>,
    /// Per window.
    pub windows: Vec<WindowLabels>,
}

/// The windows of one recording: (sidecar, float32 array bytes in `.npy`).
pub fn windows_of(
    path: &Path,
    id: &str,
    spec: WindowSpec,
) -> Result<(WindowFile, Vec<u8>), String> {
    let rec = Recording::open(path).map_err(|e| e.to_string())?;
    // The channels at the most common sample interval (the DAQ's rate).
    let mut dts: Vec<f64> = rec.waveforms.iter().map(|w| w.dt).collect();
    dts.sort_by(f64::total_cmp);
    let dt = dts
        .iter()
        .copied()
        .max_by_key(|d| dts.iter().filter(|x| (**x - d).abs() <= 1e-9 * d).count())
        .ok_or_else(|| format!("{}: no waveform channels", path.display()))?;
    let mut names = Vec::new();
    let mut units = Vec::new();
    let mut data: Vec<(f64, Vec<f64>)> = Vec::new();
    for w in rec
        .waveforms
        .iter()
        .filter(|w| (w.dt - dt).abs() <= 1e-9 * dt)
    {
        let wf = rec.waveform(&w.name).map_err(|e| e.to_string())?;
        names.push(w.name.clone());
        units.push(w.unit.clone());
        data.push((wf.t0, wf.values));
    }
    let fs = 1.0 / dt;
    let len = (spec.length * fs).round() as usize;
    let hop = ((spec.hop * fs).round() as usize).max(1);
    let n = data.iter().map(|(_, v)| v.len()).min().unwrap_or(0);
    let t0 = data
        .iter()
        .map(|(t, _)| *t)
        .fold(f64::NEG_INFINITY, f64::max);
    let count = if len == 0 || n < len {
        0
    } else {
        (n - len) / hop + 1
    };
    // Truth: contact samples (time, an edge off its seat, largest lift)
    // and impacts (time, with rebound).
    let mut contacts: Vec<(f64, bool, f64)> = Vec::new();
    let mut impacts: Vec<(f64, bool)> = Vec::new();
    if let Some(c) = rec
        .truth_series("/truth/contacts")
        .map_err(|e| e.to_string())?
    {
        // per edge: its regime codes and the code of `contact`
        let regimes: Vec<(&[f64], f64)> = c
            .signals
            .iter()
            .filter(|s| s.quantity == "regime")
            .map(|s| {
                let contact = s.levels.iter().position(|l| l == "contact").unwrap_or(0);
                (s.values.as_slice(), contact as f64)
            })
            .collect();
        let lifts: Vec<&[f64]> = c
            .signals
            .iter()
            .filter(|s| s.quantity == "lift")
            .map(|s| s.values.as_slice())
            .collect();
        for (k, &t) in c.time.iter().enumerate() {
            let off = regimes
                .iter()
                .any(|(r, contact)| r.get(k).is_some_and(|x| x != contact));
            let lift = lifts
                .iter()
                .filter_map(|l| l.get(k).copied())
                .fold(f64::NEG_INFINITY, f64::max);
            contacts.push((t, off, lift));
        }
    }
    rec.for_each_json("/truth/impacts", |_, v| {
        let t = v["time"].as_f64().unwrap_or(f64::NAN);
        impacts.push((t, v["restitution"].as_f64().unwrap_or(0.0) > 0.0));
        true
    })
    .map_err(|e| e.to_string())?;
    contacts.sort_by(|a, b| a.0.total_cmp(&b.0));
    impacts.sort_by(|a, b| a.0.total_cmp(&b.0));
    // the entries of a time-sorted list with ts <= t < te
    fn span<T>(v: &[T], t: impl Fn(&T) -> f64, ts: f64, te: f64) -> &[T] {
        let a = v.partition_point(|x| t(x) < ts);
        let b = v.partition_point(|x| t(x) < te);
        &v[a..b.max(a)]
    }
    let mut windows = Vec::with_capacity(count);
    let mut npy = npy_header(&[count, names.len(), len]);
    npy.reserve(count * names.len() * len * 4);
    for k in 0..count {
        let a = k * hop;
        let (ts, te) = (t0 + a as f64 * dt, t0 + (a + len) as f64 * dt);
        let inside = span(&contacts, |c| c.0, ts, te);
        let lifted = (!inside.is_empty())
            .then(|| inside.iter().filter(|c| c.1).count() as f64 / inside.len() as f64);
        let max_lift = inside
            .iter()
            .map(|c| c.2)
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))));
        let hits = span(&impacts, |i| i.0, ts, te);
        let rebound = hits.iter().filter(|i| i.1).count() as u64;
        let seating = hits.len() as u64 - rebound;
        windows.push(WindowLabels {
            t_start_s: ts,
            t_end_s: te,
            lifted_fraction: lifted,
            max_lift_m: max_lift.filter(|x| x.is_finite()),
            impacts_rebound: rebound,
            impacts_seating: seating,
        });
        for (_, v) in &data {
            for x in &v[a..a + len] {
                npy.extend_from_slice(&(*x as f32).to_le_bytes());
            }
        }
    }
    Ok((
        WindowFile {
            run_id: id.into(),
            length_s: spec.length,
            hop_s: spec.hop,
            samples: len,
            sample_rate_hz: fs,
            channels: names,
            units,
            windows,
        },
        npy,
    ))
}

/// NumPy format 1.0 header of a little-endian float32 C-order array.
fn npy_header(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    // magic (6) + version (2) + length (2) + dict + '\n', padded to 64
    let total = 10 + dict.len() + 1;
    dict.push_str(&" ".repeat((64 - total % 64) % 64));
    dict.push('\n');
    let mut h = b"\x93NUMPY\x01\x00".to_vec();
    h.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    h.extend_from_slice(dict.as_bytes());
    h
}

/// Writes the windows of every ok row of dataset `dir` that lacks them (or
/// has them for another spec), then `windows.parquet`.
pub fn write_all(dir: &Path, rows: &[Row], spec: WindowSpec, jobs: usize) -> Result<(), String> {
    let wd = dir.join("windows");
    std::fs::create_dir_all(&wd).map_err(|e| format!("{}: cannot create: {e}", wd.display()))?;
    let ok: Vec<&Row> = rows.iter().filter(|r| r.status == "ok").collect();
    let results = super::runner::par_map(&ok, jobs, |r| -> Result<(), String> {
        let jp = wd.join(format!("{}.json", r.run_id));
        let np = wd.join(format!("{}.npy", r.run_id));
        if let Some(f) = read_sidecar(&jp)
            && f.length_s == spec.length
            && f.hop_s == spec.hop
            && np.exists()
        {
            return Ok(());
        }
        let (f, npy) = windows_of(&dir.join(&r.path), &r.run_id, spec)?;
        write_atomic(&np, &npy).map_err(|e| format!("{}: {e}", np.display()))?;
        let text = serde_json::to_string_pretty(&f).map_err(|e| e.to_string())?;
        write_atomic(&jp, text.as_bytes()).map_err(|e| format!("{}: {e}", jp.display()))
    });
    for r in results {
        r?;
    }
    write_index(dir, rows)
}

fn read_sidecar(p: &Path) -> Option<WindowFile> {
    serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok()
}

/// `windows.parquet`: one row per window of every ok run that has windows.
pub fn write_index(dir: &Path, rows: &[Row]) -> Result<(), String> {
    let mut run = Vec::new();
    let mut cols: [Vec<Option<String>>; 4] = Default::default();
    let mut index = Vec::new();
    let mut span: [Vec<Option<f64>>; 4] = Default::default();
    let mut counts: [Vec<Option<i64>>; 2] = Default::default();
    for r in rows.iter().filter(|r| r.status == "ok") {
        let jp = dir.join("windows").join(format!("{}.json", r.run_id));
        let Some(f) = read_sidecar(&jp) else {
            return Err(format!(
                "{}: missing or unreadable (rerun with --windows)",
                jp.display()
            ));
        };
        for (k, w) in f.windows.iter().enumerate() {
            run.push(Some(r.run_id.clone()));
            cols[0].push(Some(r.split.clone()));
            cols[1].push(Some(r.label.clone()));
            cols[2].push(Some(r.configured_state.clone()));
            cols[3].push(Some(format!("windows/{}.npy", r.run_id)));
            index.push(Some(k as i64));
            span[0].push(Some(w.t_start_s));
            span[1].push(Some(w.t_end_s));
            span[2].push(w.lifted_fraction);
            span[3].push(w.max_lift_m);
            counts[0].push(Some(w.impacts_rebound as i64));
            counts[1].push(Some(w.impacts_seating as i64));
        }
    }
    let c = Column::new;
    let [split, label, state, file] = cols;
    let [ts, te, lf, ml] = span;
    let [ir, is] = counts;
    let columns = vec![
        c("run_id", "", Values::Str(run)),
        c("split", "", Values::Str(split)),
        c("label", "", Values::Str(label)),
        c("configured_state", "", Values::Str(state)),
        c("file", "", Values::Str(file)),
        c("window", "", Values::I64(index)),
        c("t_start_s", "s", Values::F64(ts)),
        c("t_end_s", "s", Values::F64(te)),
        c("lifted_fraction", "1", Values::F64(lf)),
        c("max_lift_m", "m", Values::F64(ml)),
        c("impacts_rebound", "", Values::I64(ir)),
        c("impacts_seating", "", Values::I64(is)),
    ];
    write_parquet(&dir.join("windows.parquet"), &columns, "run_id")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_parses_and_refuses() {
        assert_eq!(
            WindowSpec::parse("0.1").unwrap(),
            WindowSpec {
                length: 0.1,
                hop: 0.1
            }
        );
        assert_eq!(
            WindowSpec::parse("0.2,0.05").unwrap(),
            WindowSpec {
                length: 0.2,
                hop: 0.05
            }
        );
        for bad in ["", "0", "-1", "x", "0.1,0", "0.1,0.1,0.1", "nan"] {
            assert!(WindowSpec::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn npy_header_is_aligned_and_describes_the_array() {
        let h = npy_header(&[3, 2, 1024]);
        assert_eq!(h.len() % 64, 0);
        assert_eq!(&h[..8], b"\x93NUMPY\x01\x00");
        let text = std::str::from_utf8(&h[10..]).unwrap();
        assert!(text.contains("'shape': (3, 2, 1024)"), "{text}");
        assert!(text.ends_with('\n'));
        assert_eq!(u16::from_le_bytes([h[8], h[9]]) as usize, h.len() - 10);
    }
}
