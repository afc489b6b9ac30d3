//! The HTML report through the binary: `analyze --html` on a sample log and
//! `demo` end to end.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rotordaq"))
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq_html_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The checks every report page must pass.
fn check_page(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    assert!(
        bytes.len() < 2_000_000,
        "{path:?} is {} bytes (limit 2 MB)",
        bytes.len()
    );
    let html = String::from_utf8(bytes).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"), "{path:?}: no doctype");
    assert!(html.contains("<svg"), "{path:?}: no SVG");
    let lower = html.to_ascii_lowercase();
    assert!(!lower.contains("<script"), "{path:?}: has a script");
    // No external resources: the only URL allowed is the SVG namespace.
    let stripped = lower.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    for scheme in ["http://", "https://"] {
        assert!(
            !stripped.contains(scheme),
            "{path:?}: references an external resource ({scheme})"
        );
    }
    html
}

#[test]
fn analyze_writes_a_self_contained_page() {
    let dir = tmp_dir("analyze");
    let out = dir.join("loose.html");
    let log = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sample_logs")
        .join("paper_case1_loose.mcap");
    let o = bin()
        .arg("analyze")
        .arg(&log)
        .arg("--html")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "analyze failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.exists());
    let html = check_page(&out);
    assert!(html.contains(">2X1<"), "no 2X1 peak label");
    assert!(html.contains("pedestal_looseness"), "no looseness finding");
    for ch in ["prox13x", "prox13y", "acc_ped_y"] {
        assert!(html.contains(ch), "no channel {ch}");
    }
    assert!(html.contains("full spectrum"), "no full spectrum");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_records_analyses_and_renders_both_cases() {
    let dir = tmp_dir("demo");
    let o = bin()
        .args(["demo", "--duration", "0.5", "--out-dir"])
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "demo failed: {}\n{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    for state in ["loose", "normal"] {
        let mcap = dir.join(format!("case1_{state}.mcap"));
        assert!(mcap.exists(), "{mcap:?} missing");
        let html = dir.join(format!("case1_{state}.html"));
        assert!(html.exists(), "{html:?} missing");
        check_page(&html);
        assert!(
            stdout.contains(&html.display().to_string()),
            "path not printed"
        );
    }
    assert!(stdout.contains("pedestal_looseness"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}
