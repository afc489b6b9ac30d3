//! The one-screen summary of a [`Report`] (`analyze` and `demo` without
//! `--verbose`): the speeds, the diagnosis per location with the two or
//! three figures that decided it, and the verdict on pedestal looseness.

use super::Report;
use crate::diagnosis::{Evidence, Finding};
use std::fmt::Write;

/// Figures shown per finding.
const DECIDING: usize = 3;

impl Report {
    /// The summary text: a header, one or two lines per finding, the
    /// verdict. Every warning is kept (they say what the figures are
    /// worth); the spectra, orders, orbits and vectors are left to
    /// [`Report::render_text`], the JSON and the HTML.
    pub fn render_summary(&self) -> String {
        let mut s = String::new();
        let sp: Vec<String> = self
            .speeds
            .shafts
            .iter()
            .map(|x| format!("{} {:.0} rpm", x.name, x.rpm))
            .collect();
        let _ = writeln!(s, "{}", self.file);
        let _ = writeln!(
            s,
            "  {} channel{}, {} ({})",
            self.channels.len(),
            if self.channels.len() == 1 { "" } else { "s" },
            sp.join(", "),
            self.speeds.source
        );
        for w in &self.warnings {
            let _ = writeln!(s, "  warning: {w}");
        }
        if self.truncated {
            let _ = writeln!(s, "  warning: truncated file: analysed as far as it goes");
        }
        if let Some(e) = &self.speeds.estimate {
            let _ = writeln!(
                s,
                "  speed estimated from the spectra: {:.1} rpm, confidence {:.2}",
                e.rpm, e.confidence
            );
        }
        for f in &self.diagnosis {
            let sev = f
                .severity
                .as_deref()
                .map(|v| format!(" ({v})"))
                .unwrap_or_default();
            let _ = writeln!(
                s,
                "  {:<30} {:<6} {}{sev}, confidence {:.2}",
                f.location, f.shaft, f.fault, f.confidence
            );
            // Not assessed: why, not the figures of a rule that did not run.
            if let (Some(n), "not_assessed") = (&f.note, f.fault.as_str()) {
                for line in wrap(n, 92) {
                    let _ = writeln!(s, "      {line}");
                }
                continue;
            }
            let figs = deciding(f);
            if !figs.is_empty() {
                let _ = writeln!(s, "      {}", figs.join("; "));
            } else if let Some(n) = &f.note {
                let _ = writeln!(s, "      {n}");
            }
        }
        let loose: Vec<String> = self
            .diagnosis
            .iter()
            .filter(|f| f.fault == "pedestal_looseness")
            .map(|f| {
                let sev = f.severity.as_deref().unwrap_or("");
                format!("{} ({}, {sev})", f.location, f.shaft)
            })
            .collect();
        let assessed = self
            .diagnosis
            .iter()
            .filter(|f| f.fault != "not_assessed")
            .count();
        if loose.is_empty() {
            let _ = writeln!(
                s,
                "pedestal looseness: no ({assessed} location{} assessed)",
                if assessed == 1 { "" } else { "s" }
            );
        } else {
            let _ = writeln!(s, "pedestal looseness: yes, at {}", loose.join(", "));
        }
        s
    }
}

/// The figures that decided `f`: its required gates (but the yes/no ones,
/// which repeat another row), then the heaviest rows that agree with the
/// verdict (passed for a fault, failed for `normal`).
fn deciding(f: &Finding) -> Vec<String> {
    let fault = f.fault != "normal";
    let usable = |e: &&Evidence| e.measured.is_finite() && !e.signature.contains("(1 = yes)");
    let mut rows: Vec<&Evidence> = f
        .evidence
        .iter()
        .filter(|e| usable(e) && e.required)
        .collect();
    let mut rest: Vec<&Evidence> = f
        .evidence
        .iter()
        .filter(|e| usable(e) && !e.required && e.weight > 0.0 && e.pass == fault)
        .collect();
    // Heaviest first; the rule's own order among equals.
    rest.sort_by(|a, b| b.weight.total_cmp(&a.weight));
    rows.extend(rest);
    rows.truncate(DECIDING);
    rows.iter().map(|e| figure(e)).collect()
}

/// `2X/1X displacement-equivalent 0.606 >= 0.15`, or `... 0.0012 < 0.15`
/// for a row that failed.
fn figure(e: &Evidence) -> String {
    let cmp = match (e.comparison.as_str(), e.pass) {
        (">=", true) => ">=",
        (">=", false) => "<",
        ("<=", true) => "<=",
        ("<=", false) => ">",
        (c, _) => c,
    };
    format!(
        "{} {} {cmp} {}",
        short(&e.signature),
        num(e.measured),
        num(e.threshold)
    )
}

/// The signature's name without its qualifiers: up to the first ` (`,
/// ` at `, `, count`, `, 0.1 %` or ` displacement`.
fn short(sig: &str) -> &str {
    let cut = [
        " (",
        " at ",
        ", count",
        ", 0.1 %",
        ", displacement",
        " displacement",
    ]
    .iter()
    .filter_map(|p| sig.find(p))
    .min()
    .unwrap_or(sig.len());
    &sig[..cut]
}

/// `text` in lines of at most `width` characters, broken at spaces (a
/// longer word stands alone).
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > width {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// Integers as integers, else three significant digits.
fn num(x: f64) -> String {
    if (x == x.trunc() && x.abs() < 1e6) || x.abs() >= 100.0 {
        format!("{x:.0}")
    } else if x.abs() >= 1.0 {
        format!("{x:.2}")
    } else if x.abs() >= 0.01 {
        format!("{x:.3}")
    } else {
        format!("{x:.2e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(sig: &str, measured: f64, pass: bool, weight: f64, required: bool) -> Evidence {
        Evidence {
            signature: sig.into(),
            channel: None,
            measured,
            comparison: ">=".into(),
            threshold: 0.15,
            pass,
            weight,
            required,
        }
    }

    #[test]
    fn names_lose_their_qualifiers() {
        assert_eq!(
            short("harmonics 2X-10X at >= 10 dB over local floor, count"),
            "harmonics 2X-10X"
        );
        assert_eq!(
            short("X2-X1 line / noise floor (median bin)"),
            "X2-X1 line / noise floor"
        );
        assert_eq!(
            short("waveform tail asymmetry max(t, 1/t), 0.1 % quantiles"),
            "waveform tail asymmetry max(t, 1/t)"
        );
        assert_eq!(short("2X/1X displacement-equivalent"), "2X/1X");
        assert_eq!(short("orbit minor/major"), "orbit minor/major");
    }

    #[test]
    fn a_fault_shows_its_gate_then_its_heaviest_passed_rows() {
        let f = Finding {
            location: "node 13".into(),
            shaft: "inner".into(),
            fault: "pedestal_looseness".into(),
            severity: Some("severe".into()),
            severity_index: None,
            score: 0.8,
            confidence: 0.8,
            evidence: vec![
                row("light", 0.9, true, 0.5, false),
                row("failed heavy", 0.01, false, 3.0, false),
                row("heavy", 0.6, true, 2.0, false),
                row("gate (1 = yes)", 1.0, true, 0.0, true),
                row("families passed (a, b)", 4.0, true, 0.0, true),
                row("not applicable", f64::NAN, false, 2.0, false),
            ],
            note: None,
        };
        assert_eq!(
            deciding(&f),
            [
                "families passed 4 >= 0.150",
                "heavy 0.600 >= 0.150",
                "light 0.900 >= 0.150"
            ]
        );
        let normal = Finding {
            fault: "normal".into(),
            ..f
        };
        assert_eq!(
            deciding(&normal),
            ["families passed 4 >= 0.150", "failed heavy 0.010 < 0.150"]
        );
    }

    #[test]
    fn notes_wrap_at_spaces() {
        let w = wrap("aa bb cc dd", 5);
        assert_eq!(w, ["aa bb", "cc dd"]);
        assert_eq!(
            wrap("averyveryverylongword x", 5),
            ["averyveryverylongword", "x"]
        );
        assert!(wrap("", 5).is_empty());
    }

    #[test]
    fn numbers_keep_three_figures() {
        assert_eq!(num(9.0), "9");
        assert_eq!(num(0.6056), "0.606");
        assert_eq!(num(360.56), "361");
        assert_eq!(num(2.6337), "2.63");
        assert_eq!(num(0.0012), "1.20e-3");
    }
}
