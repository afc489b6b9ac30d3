//! The simulation ground truth of a log (`/truth/nodes`, `/truth/pedestal`,
//! `/truth/contacts`): blocks of samples of several signals
//! (`schemas/truth_block.proto`), read block by block or whole.
//!
//! Logs written before the block schema hold the same quantities as one JSON
//! message per sample (and, on `/truth/pedestal` and `/truth/contacts`, per
//! pedestal); they are read into the same blocks, one sample each, so that
//! every reader sees one form.

use super::{Recording, RecordingError};
use crate::record::{TruthBlock, TruthSignal};
use prost::Message;
use serde_json::Value;

/// The ground-truth topics rotordaq writes, in order.
pub const TRUTH_TOPICS: [&str; 3] = ["/truth/nodes", "/truth/pedestal", "/truth/contacts"];

/// Checks the fields of a block that readers rely on (every signal holds
/// `count` values, `dt` positive); per block, not per sample.
pub(super) fn check(data: &[u8]) -> Result<(), String> {
    let b = TruthBlock::decode(data).map_err(|e| e.to_string())?;
    check_block(&b)
}

fn check_block(b: &TruthBlock) -> Result<(), String> {
    if !(b.dt > 0.0 && b.dt.is_finite()) {
        return Err(format!("field dt = {:e} s is not a positive number", b.dt));
    }
    if let Some(s) = b
        .signals
        .iter()
        .find(|s| s.values.len() != b.count as usize)
    {
        return Err(format!(
            "signal `{}` holds {} values, the block's count is {}",
            s.name,
            s.values.len(),
            b.count
        ));
    }
    Ok(())
}

/// One ground-truth topic read whole: its sample times and every signal's
/// samples (in [`TruthSignal::values`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TruthSeries {
    /// Topic name.
    pub topic: String,
    /// Sample interval, s (NaN for a legacy JSON topic whose Channel
    /// metadata do not give it).
    pub dt: f64,
    /// Time of each sample, s since the run start.
    pub time: Vec<f64>,
    /// The signals in the topic's order, each with one value per sample.
    pub signals: Vec<TruthSignal>,
}

impl TruthSeries {
    /// The signal named `name` (e.g. `13.x`, `inner_roller_pedestal.B.lift`).
    pub fn signal(&self, name: &str) -> Option<&TruthSignal> {
        self.signals.iter().find(|s| s.name == name)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether the topic holds no samples.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }
}

impl Recording {
    /// The ground-truth topics the log has, in either form, in
    /// [`TRUTH_TOPICS`] order.
    pub fn truth_topics(&self) -> Vec<&'static str> {
        TRUTH_TOPICS
            .into_iter()
            .filter(|t| self.truth.contains_key(*t) || self.json.contains_key(*t))
            .collect()
    }

    /// Calls `each(block)` for every ground-truth block of `topic` in file
    /// order, until it returns false; a legacy JSON message comes as a
    /// block of one sample. Memory: one decompressed chunk. A block that
    /// does not decode here (it did in the scan) is an error naming it.
    pub fn for_each_truth_block(
        &self,
        topic: &str,
        mut each: impl FnMut(&TruthBlock) -> bool,
    ) -> Result<(), RecordingError> {
        if self.truth.contains_key(topic) {
            let mut failed = None;
            self.read_back(
                &self.truth,
                &[topic],
                |_, t, data| match TruthBlock::decode(data)
                    .map_err(|e| e.to_string())
                    .and_then(|b| check_block(&b).map(|()| b))
                {
                    Ok(b) => each(&b),
                    Err(e) => {
                        failed = Some((t, e));
                        false
                    }
                },
            )?;
            return match failed {
                None => Ok(()),
                Some((t, message)) => Err(RecordingError::BadMessage {
                    path: self.path.clone(),
                    topic: topic.to_string(),
                    log_time: (t * 1e9).round().max(0.0) as u64 + self.start_time_ns,
                    message: format!("truth block: {message}"),
                }),
            };
        }
        let dt = self.legacy_dt(topic);
        let mut k = 0u64;
        let mut failed = None;
        self.for_each_json(topic, |_, v| match legacy_block(topic, v, k, dt) {
            Ok(b) => {
                k += 1;
                each(&b)
            }
            Err(e) => {
                failed = Some(e);
                false
            }
        })?;
        match failed {
            None => Ok(()),
            Some(message) => Err(RecordingError::BadMessage {
                path: self.path.clone(),
                topic: topic.to_string(),
                log_time: 0,
                message: format!("JSON truth message {k}: {message}"),
            }),
        }
    }

    /// Every sample of ground-truth topic `topic` (`None` when the log does
    /// not have it). The signals are those of its first block; a later
    /// block with a signal the first lacks is an error. A legacy topic with
    /// one message per pedestal has one time per sample of its first
    /// signal's pedestal.
    pub fn truth_series(&self, topic: &str) -> Result<Option<TruthSeries>, RecordingError> {
        if !self.truth.contains_key(topic) && !self.json.contains_key(topic) {
            return Ok(None);
        }
        let mut out = TruthSeries {
            topic: topic.to_string(),
            dt: f64::NAN,
            ..TruthSeries::default()
        };
        let legacy = !self.truth.contains_key(topic);
        let mut failed = None;
        let mut blocks = 0u64;
        self.for_each_truth_block(topic, |b| {
            if out.signals.is_empty() && out.time.is_empty() {
                out.dt = b.dt;
                out.signals = b
                    .signals
                    .iter()
                    .map(|s| TruthSignal {
                        values: Vec::new(),
                        ..s.clone()
                    })
                    .collect();
            }
            // a legacy per-pedestal message adds to its own signals
            let legacy_extra = b.signals.iter().any(|s| out.signal(&s.name).is_none());
            if legacy_extra && legacy {
                for s in &b.signals {
                    out.signals.push(TruthSignal {
                        values: Vec::new(),
                        ..s.clone()
                    });
                }
            } else if legacy_extra {
                failed = Some(format!(
                    "block {blocks} (t0 {} s) has signals the topic's first block lacks",
                    b.t0
                ));
                return false;
            }
            let timed = out
                .signals
                .first()
                .is_none_or(|first| b.signals.iter().any(|s| s.name == first.name));
            if timed {
                out.time.push(b.t0);
                out.time
                    .extend((1..b.count).map(|k| b.t0 + f64::from(k) * b.dt));
            }
            for s in &b.signals {
                if let Some(o) = out.signals.iter_mut().find(|o| o.name == s.name) {
                    o.values.extend_from_slice(&s.values);
                }
            }
            blocks += 1;
            true
        })?;
        match failed {
            None => Ok(Some(out)),
            Some(message) => Err(RecordingError::BadMessage {
                path: self.path.clone(),
                topic: topic.to_string(),
                log_time: 0,
                message,
            }),
        }
    }

    /// A legacy truth topic's sample interval from its Channel metadata
    /// (`sample_interval_s`), NaN when absent.
    fn legacy_dt(&self, topic: &str) -> f64 {
        self.sample_intervals
            .get(topic)
            .copied()
            .unwrap_or(f64::NAN)
    }
}

/// A legacy JSON truth message (`rotordaq.TruthNodes`, `TruthPedestal` or
/// `TruthContacts`) as a block of one sample, index `k`.
fn legacy_block(topic: &str, v: &Value, k: u64, dt: f64) -> Result<TruthBlock, String> {
    let num = |v: &Value, key: &str| {
        v[key]
            .as_f64()
            .ok_or_else(|| format!("`{key}` is not a number ({})", v[key]))
    };
    let text = |v: &Value, key: &str| {
        v[key]
            .as_str()
            .map(str::to_string)
            .ok_or_else(|| format!("`{key}` is not a string ({})", v[key]))
    };
    let signal = |name: String, unit: &str, quantity: &str, value: f64| TruthSignal {
        name,
        unit: unit.into(),
        quantity: quantity.into(),
        values: vec![value],
        ..TruthSignal::default()
    };
    let mut signals = Vec::new();
    match topic {
        "/truth/nodes" => {
            for n in v["nodes"].as_array().into_iter().flatten() {
                let id = n["node"]
                    .as_u64()
                    .and_then(|id| u32::try_from(id).ok())
                    .ok_or_else(|| format!("a node without a node number ({})", n["node"]))?;
                for q in ["x", "y"] {
                    signals.push(TruthSignal {
                        node: id,
                        ..signal(format!("{id}.{q}"), "m", q, num(n, q)?)
                    });
                }
            }
        }
        "/truth/pedestal" => {
            let p = text(v, "pedestal")?;
            for (q, unit) in [("zx", "m"), ("zy", "m"), ("theta", "rad")] {
                signals.push(TruthSignal {
                    pedestal: p.clone(),
                    ..signal(format!("{p}.{q}"), unit, q, num(v, q)?)
                });
            }
        }
        _ => {
            let p = text(v, "pedestal")?;
            let levels: Vec<String> = crate::model::Regime::ALL
                .iter()
                .map(|r| r.name().to_string())
                .collect();
            for e in v["edges"].as_array().into_iter().flatten() {
                let edge = text(e, "edge")?;
                let r = text(e, "regime")?;
                let code = crate::model::Regime::from_name(&r)
                    .ok_or_else(|| format!("regime `{r}`, expected contact, lifted or capped"))?
                    .code();
                let of = |s: TruthSignal| TruthSignal {
                    pedestal: p.clone(),
                    edge: edge.clone(),
                    ..s
                };
                signals.push(of(signal(
                    format!("{p}.{edge}.lift"),
                    "m",
                    "lift",
                    num(e, "lift")?,
                )));
                signals.push(of(TruthSignal {
                    levels: levels.clone(),
                    ..signal(format!("{p}.{edge}.regime"), "", "regime", f64::from(code))
                }));
            }
        }
    }
    Ok(TruthBlock {
        t0: num(v, "time")?,
        dt,
        first_index: k,
        count: 1,
        signals,
    })
}
