//! Which shaft speeds the analysis uses, and how far to trust them.
//!
//! Order of authority: keyphasor events (measured), `--speed` (the user's
//! override), the run metadata `speeds_rpm` (a *nominal*: a mapping's
//! `[speeds]` or a commanded speed, refined from the data within
//! +-[`DECLARED_WINDOW`]), else the harmonic-family estimate
//! ([`crate::analysis::speed`]). A nominal is checked against the data: it
//! is refined when the data show a family near it, replaced (with a
//! warning) when the data clearly put the only convincing family
//! elsewhere, and kept (with a warning) when the data confirm nothing.

use super::{ChannelReport, Report, ShaftSpeed, SpeedEstimateReport, SpeedOverride};
use crate::analysis::speed::{SpeedEstimate, estimate_speed_on};
use std::collections::BTreeMap;

/// Search range of the shaft 1X when the speed is estimated from the data.
pub const SPEED_SEARCH_RANGE_HZ: (f64, f64) = (5.0, 200.0);
/// A declared nominal is refined within this relative window: induction
/// motor slip (1-5 %) and tabled or commanded speeds stay inside it.
pub const DECLARED_WINDOW: f64 = 0.05;
/// The refined and declared speeds "disagree" (warning) beyond this: a 1 %
/// error moves the 10th order by a tenth of an order spacing.
pub const DISAGREE: f64 = 0.01;
/// The data overrule a declaration only when the estimate's confidence is
/// at least this and the best family near the declaration scores under
/// [`OVERRIDE_RATIO`] of the estimate's spacing score (a harmonic of the
/// true 1X scores 10-15 % less, so a declaration at 2X-6X is overruled).
pub const OVERRIDE_CONFIDENCE: f64 = 0.5;
pub const OVERRIDE_RATIO: f64 = 0.9;
/// Baseline and log run "at the same speed" within this.
pub const BASELINE_SPEED_TOLERANCE: f64 = 0.03;

/// The chosen speeds and how.
pub(super) struct Resolved {
    pub speeds: BTreeMap<String, f64>,
    pub source: &'static str,
    pub note: String,
    pub declared: BTreeMap<String, f64>,
    pub estimate: Option<SpeedEstimateReport>,
}

fn report(e: &SpeedEstimate, search: &str) -> SpeedEstimateReport {
    SpeedEstimateReport {
        hz: e.frequency_hz,
        rpm: e.rpm,
        search: search.into(),
        confidence: e.confidence,
        definition: "agreement x harmonics x margin: channels picking the same 1X / channels, \
                     harmonics 1X-4X found / 4, min(1, margin / 0.1) with margin = 1 - spacing \
                     score of the runner-up / spacing score of the estimate"
            .into(),
        margin: e.margin,
        runner_up_hz: e.runner_up_hz,
        set_aside_hz: e.set_aside_hz,
        harmonics_found: e.harmonics_found,
        channels_agreeing: e.channels_agreeing,
        channels: e.channels,
    }
}

/// Picks the speeds. `kp`: keyphasor medians; `md`: metadata nominals;
/// `chans`: (samples, fs) of the channels for the estimate, named
/// `names`, whose shaft is `shaft`.
#[allow(clippy::too_many_arguments)]
pub(super) fn resolve(
    file: &str,
    kp: BTreeMap<String, f64>,
    md: BTreeMap<String, f64>,
    overrides: &[SpeedOverride],
    chans: &[(&[f64], f64)],
    names: &[&str],
    shaft: String,
    warnings: &mut Vec<String>,
    threads: usize,
) -> Result<Resolved, String> {
    let plain = |speeds, source, note: &str| Resolved {
        speeds,
        source,
        note: note.to_string(),
        declared: BTreeMap::new(),
        estimate: None,
    };
    if !kp.is_empty() {
        if !overrides.is_empty() {
            let given: Vec<String> = kp.iter().map(|(s, r)| format!("{s}={r:.1}rpm")).collect();
            warnings.push(format!(
                "--speed ignored: the log's keyphasors give {}",
                given.join(",")
            ));
        }
        return Ok(plain(kp, "keyphasor", "median of the keyphasor events"));
    }
    if !overrides.is_empty() {
        let m = overrides.iter().map(|s| (s.shaft.clone(), s.rpm)).collect();
        return Ok(plain(m, "command_line", "--speed"));
    }
    let over = names.join(", ");
    let (lo, hi) = SPEED_SEARCH_RANGE_HZ;
    if md.is_empty() {
        let est = estimate_speed_on(chans, SPEED_SEARCH_RANGE_HZ, None, threads)
            .global
            .ok_or_else(|| {
                format!("{file}: no speed source and no harmonic family to estimate one from (give --speed)")
            })?;
        let mut m = BTreeMap::new();
        m.insert(shaft, est.rpm);
        return Ok(Resolved {
            speeds: m,
            source: "estimated",
            note: format!(
                "no keyphasor, --speed or metadata: 1X of a single shaft estimated by a harmonic-family search ({lo}-{hi} Hz, {} harmonics found, confidence {:.2}) over {over}",
                est.harmonics_found, est.confidence
            ),
            declared: BTreeMap::new(),
            estimate: Some(report(&est, "whole range")),
        });
    }
    // Declared nominals: refine each within the window.
    let pct = 100.0 * DECLARED_WINDOW;
    let mut speeds = BTreeMap::new();
    let mut notes = Vec::new();
    let mut estimate = None;
    let single = md.len() == 1;
    let mut source = "metadata";
    for (name, &nominal) in &md {
        let s = estimate_speed_on(
            chans,
            SPEED_SEARCH_RANGE_HZ,
            Some((nominal / 60.0, DECLARED_WINDOW)),
            threads,
        );
        let inside = |e: &SpeedEstimate| (e.rpm / nominal - 1.0).abs() <= DECLARED_WINDOW;
        // The whole-range estimate, when it lies outside the window (only
        // one shaft: two declared shafts share the spectrum).
        let elsewhere = s.global.filter(|g| single && !inside(g));
        let overrule = elsewhere.filter(|g| {
            g.confidence >= OVERRIDE_CONFIDENCE
                && s.near
                    .is_none_or(|w| w.spacing < OVERRIDE_RATIO * g.spacing)
        });
        if let Some(g) = overrule {
            warnings.push(format!(
                "declared speed of {name} looks wrong: the run metadata gives {nominal:.1} rpm, but the data's harmonic family is at {:.1} rpm ({:.2} x the declaration, confidence {:.2}{}): {:.1} rpm used",
                g.rpm,
                g.rpm / nominal,
                g.confidence,
                s.near.map_or(", nothing near the declaration".to_string(), |w| format!(
                    ", the best family within +-{pct} % of it, at {:.1} rpm, scores {:.2} of it",
                    w.rpm,
                    w.spacing / g.spacing
                )),
                g.rpm
            ));
            speeds.insert(name.clone(), g.rpm);
            notes.push(format!(
                "{name}: declared {nominal:.1} rpm overruled by the harmonic-family estimate {:.1} rpm",
                g.rpm
            ));
            estimate = Some(report(&g, "whole range"));
            source = "estimated";
            continue;
        }
        if let Some(w) = s.near {
            let rel = w.rpm / nominal - 1.0;
            if rel.abs() > DISAGREE {
                warnings.push(format!(
                    "declared speed of {name} ({nominal:.1} rpm) and the data ({:.1} rpm, {:+.1} %) disagree: the refined {:.1} rpm used",
                    w.rpm,
                    100.0 * rel,
                    w.rpm
                ));
            }
            if let Some(g) = elsewhere {
                warnings.push(format!(
                    "{name}: the strongest harmonic family is at {:.1} rpm (confidence {:.2}), outside +-{pct} % of the declared {nominal:.1} rpm; the declaration (refined) is kept",
                    g.rpm, g.confidence
                ));
            }
            speeds.insert(name.clone(), w.rpm);
            notes.push(format!(
                "{name}: declared {nominal:.1} rpm, refined to {:.1} rpm ({:+.2} %) from the data within +-{pct} %",
                w.rpm,
                100.0 * rel
            ));
            if estimate.is_none() {
                estimate = Some(report(&w, "within +-5 % of the declared speed"));
            }
        } else {
            warnings.push(format!(
                "the data cannot confirm the declared speed of {name} ({nominal:.1} rpm): no harmonic family within +-{pct} %{}; the declaration is kept",
                elsewhere.map_or(String::new(), |g| format!(
                    " (the strongest, at {:.1} rpm, has confidence {:.2} only)",
                    g.rpm, g.confidence
                ))
            ));
            speeds.insert(name.clone(), nominal);
            notes.push(format!("{name}: declared {nominal:.1} rpm, not confirmed"));
        }
    }
    Ok(Resolved {
        speeds,
        source,
        note: format!(
            "run metadata speeds_rpm (nominal), checked by a harmonic-family search over {over}: {}",
            notes.join("; ")
        ),
        declared: md,
        estimate,
    })
}

/// Checks that a baseline ran at this log's speed (within
/// [`BASELINE_SPEED_TOLERANCE`]) and at a sample rate covering the same
/// orders; a warning when not. Returns the note for the baseline section.
/// Lines are compared by order label (`1X1`, `2X1`, ...), i.e. in orders,
/// so a small speed difference moves no line out of the comparison.
pub(super) fn baseline_compatibility(
    b: &Report,
    shafts: &[ShaftSpeed],
    channels: &[ChannelReport],
    warnings: &mut Vec<String>,
) -> String {
    let mut notes = Vec::new();
    let mut ok = true;
    for s in shafts {
        let Some(bs) = b.speeds.shafts.iter().find(|x| x.label == s.label) else {
            continue;
        };
        let rel = s.rpm / bs.rpm - 1.0;
        if rel.abs() > BASELINE_SPEED_TOLERANCE {
            ok = false;
            warnings.push(format!(
                "baseline {} runs at {:.1} rpm ({}), this log at {:.1} rpm ({:+.1} %, more than {} %): order amplitudes at different speeds are not comparable (the response to the same fault changes with speed)",
                b.file,
                bs.rpm,
                bs.label,
                s.rpm,
                100.0 * rel,
                100.0 * BASELINE_SPEED_TOLERANCE
            ));
        } else {
            notes.push(format!(
                "{} {:.1} rpm vs baseline {:.1} rpm ({:+.1} %)",
                s.label,
                s.rpm,
                bs.rpm,
                100.0 * rel
            ));
        }
    }
    for c in channels {
        let Some(bc) = b.channels.iter().find(|x| x.name == c.name) else {
            continue;
        };
        if c.sample_rate_hz == bc.sample_rate_hz {
            continue;
        }
        // Usable band: fs / 2.56 (the anti-alias filter's pass band).
        let top = |x: &ChannelReport| {
            x.orders
                .iter()
                .filter(|o| o.frequency_hz.is_finite())
                .map(|o| o.frequency_hz)
                .fold(0.0, f64::max)
        };
        let need = top(c).max(top(bc));
        let band = c.sample_rate_hz.min(bc.sample_rate_hz) / 2.56;
        if need > band {
            ok = false;
            warnings.push(format!(
                "baseline {}: {} sampled at {} Hz there and {} Hz here; the lower rate's band ({band:.0} Hz) does not cover the orders compared (up to {need:.0} Hz)",
                b.file, c.name, bc.sample_rate_hz, c.sample_rate_hz
            ));
        } else {
            notes.push(format!(
                "{} at {} Hz vs {} Hz, both covering the orders compared",
                c.name, c.sample_rate_hz, bc.sample_rate_hz
            ));
        }
    }
    format!(
        "{}; lines compared by order label: {}",
        if ok {
            "baseline compatible"
        } else {
            "baseline NOT compatible (see warnings)"
        },
        if notes.is_empty() {
            "no shaft or channel in common".to_string()
        } else {
            notes.join(", ")
        }
    )
}
