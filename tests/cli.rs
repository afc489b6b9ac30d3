//! The analysis commands of the physics core, through the binary: output
//! shapes and the physics they must show.

use std::process::Command;

fn run(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

fn json(args: &[&str]) -> serde_json::Value {
    let (ok, out, err) = run(args);
    assert!(ok, "{args:?} failed: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: not JSON ({e}): {out}"))
}

/// At rest the isotropic rig's modes come in x/y pairs of equal frequency;
/// spinning splits each pair into a backward mode below and a forward mode
/// above the rest frequency (gyroscopic stiffening).
#[test]
fn modes_split_into_backward_and_forward_whirl() {
    let rest = json(&[
        "modes", "--speed", "inner=0", "--speed", "outer=0", "--json",
    ]);
    let spin = json(&["modes", "--json"]);
    let f = |v: &serde_json::Value, i: usize| v["modes"][i]["frequency_hz"].as_f64().unwrap();
    let (f0a, f0b) = (f(&rest, 0), f(&rest, 1));
    assert!((f0a / f0b - 1.0).abs() < 1e-4, "pair at rest: {f0a} {f0b}");
    for m in rest["modes"].as_array().unwrap() {
        let z = m["damping_ratio"].as_f64().unwrap();
        assert!(z > 0.0 && z < 1.0, "{m}");
    }
    assert_eq!(spin["modes"][0]["whirl"], "backward");
    assert_eq!(spin["modes"][1]["whirl"], "forward");
    assert!(
        f(&spin, 0) < f0a && f(&spin, 1) > f0b,
        "split {} / {} around {f0a}",
        f(&spin, 0),
        f(&spin, 1)
    );
}

/// The Campbell diagram's first forward branch rises with speed and its
/// first backward branch falls.
#[test]
fn campbell_branches_diverge_with_speed() {
    let (ok, out, err) = run(&[
        "campbell", "--from", "0", "--to", "8000", "--steps", "5", "--count", "4", "--csv",
    ]);
    assert!(ok, "{err}");
    let rows: Vec<Vec<String>> = out
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 5);
    let (first, last) = (&rows[0], &rows[4]);
    // columns: rpm, mode1_hz, mode1_whirl, mode2_hz, mode2_whirl, ...
    let hz = |r: &Vec<String>, j: usize| r[1 + 2 * j].parse::<f64>().unwrap();
    let backward = (0..4).find(|&j| last[2 + 2 * j] == "backward").unwrap();
    let forward = (0..4).find(|&j| last[2 + 2 * j] == "forward").unwrap();
    assert!(
        hz(last, forward) > hz(first, forward),
        "forward branch does not rise"
    );
    assert!(
        hz(last, backward) < hz(first, backward),
        "backward branch does not fall"
    );
}

/// `campbell --html` writes the diagram as a page: one SVG, and the
/// critical speeds of the shipped run-up's rig in its table (the inner
/// shaft's 1X crossing the first forward branch near 2658 rpm, the
/// outer's near 2620 rpm of the outer shaft: where the steady-state
/// `unbalance-response` of the same rig peaks, 2660 +- 10 rpm inner, and
/// as `tests/vectors.rs` finds them in the Bode plots).
#[test]
fn campbell_html_page_marks_the_critical_speeds() {
    let out = std::env::temp_dir().join(format!("rotordaq-campbell-{}.html", std::process::id()));
    let (ok, text, err) = run(&[
        "campbell",
        "--config",
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/configs/paper_case1_runup_normal.toml"
        ),
        "--from",
        "1800",
        "--to",
        "3400",
        "--steps",
        "33",
        "--count",
        "6",
        "--html",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let page = std::fs::read_to_string(&out).unwrap();
    let _ = std::fs::remove_file(&out);
    assert_eq!(page.matches("<svg").count(), 1);
    for (shaft, rpm) in [("inner", 2658.0), ("outer", 2620.0)] {
        let row = page
            .split("<tr>")
            .find(|r| r.starts_with(&format!("<td>1X {shaft}</td>")))
            .unwrap_or_else(|| panic!("no 1X {shaft} row"));
        let cells: Vec<f64> = row
            .split("<td class=\"n\">")
            .skip(1)
            .map(|c| c.split('<').next().unwrap().parse().unwrap())
            .collect();
        let v = cells[0];
        assert!((v / rpm - 1.0).abs() < 2e-3, "{shaft}: {v}");
        // a crossing of the 1X line: the branch's frequency is the shaft's
        // speed there
        assert!(
            (cells[3] / (v / 60.0) - 1.0).abs() < 1e-3,
            "{shaft}: {cells:?}"
        );
        assert!(text.contains(&format!("1X {shaft}:")), "{text}");
    }
}

/// The unbalance response is largest near the disks and grows with the
/// square of speed well below the first critical speed.
#[test]
fn unbalance_response_scales_with_speed_squared_below_resonance() {
    let low = json(&[
        "unbalance-response",
        "--speed",
        "inner=300",
        "--speed",
        "outer=0",
        "--json",
    ]);
    let high = json(&[
        "unbalance-response",
        "--speed",
        "inner=600",
        "--speed",
        "outer=0",
        "--json",
    ]);
    let amp = |v: &serde_json::Value, node: u64| {
        let nodes = v["responses"][0]["nodes"].as_array().unwrap();
        let n = nodes.iter().find(|n| n["node"] == node).unwrap();
        n["y_amplitude_m"].as_f64().unwrap()
    };
    // 5 and 10 Hz, far below the first mode f1: a single mode gives
    // 4 (1 - (5/f1)^2) / (1 - (10/f1)^2); the higher modes add well under 1%
    let rest = json(&[
        "modes", "--speed", "inner=0", "--speed", "outer=0", "--json",
    ]);
    let f1 = rest["modes"][0]["frequency_hz"].as_f64().unwrap();
    let expect = 4.0 * (1.0 - (5.0 / f1).powi(2)) / (1.0 - (10.0 / f1).powi(2));
    let ratio = amp(&high, 11) / amp(&low, 11);
    assert!(
        (ratio / expect - 1.0).abs() < 0.01,
        "ratio {ratio}, single-mode {expect}"
    );
    assert_eq!(high["responses"][0]["excited_by"], "inner");
}
