//! `analyze --foxglove-log OUT.mcap`: the report's diagnosis findings as
//! Foxglove's well-known `foxglove.Log` messages on `/diagnosis`, in a
//! small sidecar MCAP on the analysed log's timeline (its `start_time_ns`
//! plus the time of the analysed span's start). Opened together with the
//! log in Foxglove, the findings show in the Log panel at that point of the
//! recording (`docs/recording.md`, "Diagnosis sidecar").

use super::Report;
use crate::diagnosis::{Evidence, Finding};
use crate::record::{LogLevel, RecordError, RecordSummary, Recorder, RecorderOptions};
use crate::recording::Recording;
use std::collections::BTreeMap;
use std::path::Path;

/// Topic of the findings.
pub const DIAGNOSIS_TOPIC: &str = "/diagnosis";
/// The `name` (process) field of the messages.
pub const LOG_NAME: &str = "rotordaq analyze";
/// Evidence rows quoted per finding (the heaviest that support it).
pub const KEY_EVIDENCE: usize = 4;

/// The level of a finding: ERROR for a fault graded `severe`, WARNING for
/// any other fault, INFO for a conclusion that finds none (`normal`,
/// `not_assessed`).
pub fn finding_level(f: &Finding) -> LogLevel {
    match (f.fault.as_str(), f.severity.as_deref()) {
        ("normal" | "not_assessed", _) => LogLevel::Info,
        (_, Some("severe")) => LogLevel::Error,
        _ => LogLevel::Warning,
    }
}

/// A number in 4 significant digits, in exponent form outside 1e-3..1e5.
fn num(x: f64) -> String {
    if !x.is_finite() {
        "n/a".into()
    } else if x == 0.0 {
        "0.000".into()
    } else if (1e-3..1e5).contains(&x.abs()) {
        let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

/// One evidence row: `2X/1X displacement-equivalent 0.6056 >= 0.15 pass (prox13y)`.
fn evidence_text(e: &Evidence) -> String {
    let verdict = if !e.measured.is_finite() {
        "n/a"
    } else if e.pass {
        "pass"
    } else {
        "fail"
    };
    let channel = e
        .channel
        .as_deref()
        .map(|c| format!(" ({c})"))
        .unwrap_or_default();
    format!(
        "{} {} {} {} {verdict}{channel}",
        e.signature,
        num(e.measured),
        e.comparison,
        num(e.threshold)
    )
}

/// The message of a finding: where, what (severity, score, confidence),
/// its note, and its key evidence: the measured rows that support the
/// conclusion (passed for a fault, failed for `normal`), heaviest first,
/// at most [`KEY_EVIDENCE`].
pub fn finding_message(f: &Finding) -> String {
    let found = !matches!(f.fault.as_str(), "normal" | "not_assessed");
    let mut s = format!("{} ({} shaft): {}", f.location, f.shaft, f.fault);
    if let Some(sev) = &f.severity {
        s += &format!(", {sev}");
    }
    if f.fault == "normal" {
        s += ", no fault found";
    }
    s += &format!(
        " (score {}, confidence {})",
        num(f.score),
        num(f.confidence)
    );
    if let Some(n) = &f.note {
        s += &format!("; {n}");
    }
    let mut rows: Vec<&Evidence> = f
        .evidence
        .iter()
        .filter(|e| e.measured.is_finite() && e.pass == found && (e.weight > 0.0 || e.required))
        .collect();
    // (stable: equal weights keep the rule's order)
    rows.sort_by(|a, b| b.weight.total_cmp(&a.weight));
    if !rows.is_empty() {
        let key: Vec<String> = rows
            .iter()
            .take(KEY_EVIDENCE)
            .map(|e| evidence_text(e))
            .collect();
        s += &format!("; key evidence: {}", key.join("; "));
    }
    s
}

/// Start of the analysed span, s from the log's t = 0: the earliest first
/// sample of the channels in the report (0 without any). The findings
/// carry no time of their own: each is a conclusion over the whole span.
pub fn span_start(report: &Report, rec: &Recording) -> f64 {
    let t = report
        .channels
        .iter()
        .filter_map(|c| rec.waveforms.iter().find(|w| w.name == c.name))
        .map(|w| w.t_start)
        .fold(f64::INFINITY, f64::min);
    if t.is_finite() { t } else { 0.0 }
}

/// Writes the findings of `report` (of the log `rec`) to `path` as
/// `foxglove.Log` messages on [`DIAGNOSIS_TOPIC`], one per finding (one
/// INFO message when there is none), at the analysed span's start on the
/// log's timeline, with a `diagnosis` metadata record naming the log.
pub fn write_diagnosis_log(
    report: &Report,
    rec: &Recording,
    path: &Path,
) -> Result<RecordSummary, RecordError> {
    let opts = RecorderOptions::new()
        .start_time_ns(rec.start_time_ns)
        .overall(false);
    let mut out = Recorder::create(path, opts)?;
    // (not before the epoch: log times are unsigned)
    let t = span_start(report, rec).max(-(rec.start_time_ns as f64) * 1e-9);
    let meta: BTreeMap<String, String> = [
        ("source", LOG_NAME.to_string()),
        ("software_version", env!("CARGO_PKG_VERSION").to_string()),
        ("analysed_file", report.file.clone()),
        ("start_time_ns", rec.start_time_ns.to_string()),
        (
            "start_time",
            crate::config::timestamp::format_rfc3339_utc(rec.start_time_ns),
        ),
        ("span_start_s", t.to_string()),
        ("findings", report.diagnosis.len().to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    out.add_metadata("diagnosis", meta)?;
    if report.diagnosis.is_empty() {
        out.write_log(
            DIAGNOSIS_TOPIC,
            t,
            LogLevel::Info,
            LOG_NAME,
            "no diagnosis findings (no location with channels to assess)",
        )?;
    }
    for f in &report.diagnosis {
        out.write_log(
            DIAGNOSIS_TOPIC,
            t,
            finding_level(f),
            LOG_NAME,
            &finding_message(f),
        )?;
    }
    out.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(sig: &str, measured: f64, pass: bool, weight: f64) -> Evidence {
        Evidence {
            signature: sig.into(),
            channel: Some("prox13y".into()),
            measured,
            comparison: ">=".into(),
            threshold: 0.15,
            pass,
            weight,
            required: false,
        }
    }

    fn finding(fault: &str, severity: Option<&str>) -> Finding {
        Finding {
            location: "node 13".into(),
            shaft: "inner".into(),
            fault: fault.into(),
            severity: severity.map(Into::into),
            severity_index: None,
            score: 0.7857,
            confidence: 0.5,
            evidence: vec![
                row("light", 1.0, true, 0.5),
                row("2X/1X", 0.6056, true, 2.0),
                row("failed", 0.01, false, 1.5),
                row("n/a", f64::NAN, true, 3.0),
            ],
            note: None,
        }
    }

    #[test]
    fn levels_follow_the_conclusion_and_severity() {
        let level = |fault, sev| finding_level(&finding(fault, sev));
        assert_eq!(level("pedestal_looseness", Some("severe")), LogLevel::Error);
        assert_eq!(
            level("pedestal_looseness", Some("slight")),
            LogLevel::Warning
        );
        assert_eq!(level("unbalance", None), LogLevel::Warning);
        assert_eq!(level("normal", None), LogLevel::Info);
        assert_eq!(level("not_assessed", None), LogLevel::Info);
    }

    #[test]
    fn message_quotes_the_supporting_evidence_heaviest_first() {
        let m = finding_message(&finding("pedestal_looseness", Some("severe")));
        assert!(
            m.starts_with("node 13 (inner shaft): pedestal_looseness, severe (score 0.7857"),
            "{m}"
        );
        let a = m.find("2X/1X 0.6056 >= 0.1500 pass (prox13y)").unwrap();
        let b = m.find("light 1.000").unwrap();
        assert!(a < b, "{m}");
        assert!(!m.contains("failed") && !m.contains("n/a"), "{m}");
        // a `normal` conclusion quotes the rows that failed
        let m = finding_message(&finding("normal", None));
        assert!(
            m.contains("no fault found") && m.contains("failed 0.01000"),
            "{m}"
        );
        assert!(!m.contains("2X/1X"), "{m}");
    }

    #[test]
    fn numbers_keep_four_digits() {
        assert_eq!(num(0.6055767608954425), "0.6056");
        assert_eq!(num(360.559212032415), "360.6");
        assert_eq!(num(9.0), "9.000");
        assert_eq!(num(0.0), "0.000");
        assert_eq!(num(1.2e-6), "1.200e-6");
        assert_eq!(num(f64::NAN), "n/a");
    }
}
