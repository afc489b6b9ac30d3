//! The HTML report draws a waterfall when the speed varies (a run-up of
//! the inner shaft from 3000 to 4200 rpm) and not at constant speed.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rotordaq"))
}

/// Simulates the paper's case 1 (loose) for 2 s with `extra` appended to
/// the run config, analyses it with --html and --json: (html, json).
fn run(name: &str, extra: &str) -> (String, serde_json::Value) {
    let dir = std::env::temp_dir().join(format!("rotordaq_wf_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    std::fs::copy(
        root.join("reference_rig.toml"),
        dir.join("reference_rig.toml"),
    )
    .unwrap();
    let case = std::fs::read_to_string(root.join("paper_case1_loose.toml")).unwrap();
    // Top-level keys must come before the first table.
    let case = if extra.is_empty() {
        case
    } else {
        case.replace("inner = 4200.0", "inner = 3000.0").replacen(
            "[speeds]",
            &format!("{extra}\n[speeds]"),
            1,
        )
    };
    let cfg = dir.join("run.toml");
    std::fs::write(&cfg, case).unwrap();
    let mcap = dir.join("run.mcap");
    let o = bin()
        .arg("simulate")
        .arg("--config")
        .arg(&cfg)
        .args(["--duration", "2", "--run-in", "0.2", "--out"])
        .arg(&mcap)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (html, json) = (dir.join("r.html"), dir.join("r.json"));
    let o = bin()
        .arg("analyze")
        .arg(&mcap)
        .arg("--html")
        .arg(&html)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (
        std::fs::read_to_string(html).unwrap(),
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap(),
    )
}

#[test]
fn run_up_has_a_waterfall_constant_speed_has_none() {
    let (html, r) = run(
        "ramp",
        "[[speed_ramps]]\nshaft = \"inner\"\nto_rpm = 4200.0\nstart = 0.0\nend = 2.0\n",
    );
    assert!(html.contains(">Waterfall</h2>"), "no waterfall section");
    assert!(html.contains("waterfall</title>"));
    let w = &r["waterfall"];
    let inner = w["shafts"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["shaft"] == "inner")
        .unwrap();
    let (lo, hi) = (
        inner["min_rpm"].as_f64().unwrap(),
        inner["max_rpm"].as_f64().unwrap(),
    );
    // 3000 -> 4200 rpm over the 2 s recorded (first event skipped).
    assert!(
        (lo - 3000.0).abs() < 60.0 && (hi - 4200.0).abs() < 30.0,
        "{lo} {hi}"
    );
    // Slices capped: at most 80 columns per channel plot.
    let (html_c, r_c) = run("const", "");
    assert!(r_c["waterfall"].is_null());
    assert!(!html_c.contains(">Waterfall</h2>"));
}
