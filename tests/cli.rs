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

/// The JSON document an interactive page embeds for its script.
fn page_data(page: &str) -> serde_json::Value {
    let open = "<script type=\"application/json\" id=\"report-data\">";
    let start = page.find(open).expect("no report-data script") + open.len();
    let len = page[start..]
        .find("</script>")
        .expect("unclosed report-data");
    serde_json::from_str(&page[start..start + len]).expect("report-data is not JSON")
}

/// `analyze --interactive` needs `--html`; with it the page embeds, per
/// analysed channel, 5 revolutions of the slower shaft of waveform and the
/// analysis's own spectrum (its bin spacing, its order amplitudes), each
/// series within the stated point bound, and loads nothing from the network.
#[test]
fn analyze_interactive_page_embeds_the_analysed_data() {
    let log = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/sample_logs/paper_case1_loose.mcap"
    );
    let (ok, out, err) = run(&["analyze", log, "--interactive"]);
    assert!(!ok && out.is_empty(), "{out}");
    assert!(err.contains("--interactive needs --html"), "{err}");

    let page_path =
        std::env::temp_dir().join(format!("rotordaq-interactive-{}.html", std::process::id()));
    let report = json(&[
        "analyze",
        log,
        "--json",
        "-",
        "--html",
        page_path.to_str().unwrap(),
        "--interactive",
        "--units",
        "si",
    ]);
    let page = std::fs::read_to_string(&page_path).unwrap();
    // the default (metric) units: the probes' spectra in um pk-pk, 2e6 times
    // the SI 0-pk values, the accelerometer's as they are (m/s^2 0-pk)
    let (ok, _, err) = run(&[
        "analyze",
        log,
        "--html",
        page_path.to_str().unwrap(),
        "--interactive",
    ]);
    assert!(ok, "{err}");
    let metric = page_data(&std::fs::read_to_string(&page_path).unwrap());
    let si = page_data(&page);
    for (m, s) in metric["channels"]
        .as_array()
        .unwrap()
        .iter()
        .zip(si["channels"].as_array().unwrap())
    {
        let k = if m["name"].as_str().unwrap().starts_with("prox") {
            assert_eq!(m["unit"], "µm pk-pk");
            2e6
        } else {
            1.0
        };
        let (a, b) = (
            m["spec"]["y"][100].as_f64().unwrap(),
            s["spec"]["y"][100].as_f64().unwrap(),
        );
        assert!(
            (a - k * b).abs() <= 1e-5 * a.abs(),
            "{}: {a} vs {b}",
            m["name"]
        );
    }
    let _ = std::fs::remove_file(&page_path);
    assert!(page.len() < 2_000_000, "{} bytes", page.len());
    assert!(page.starts_with("<!DOCTYPE html>") && !page.contains("<svg"));
    let lower = page.to_ascii_lowercase();
    for attr in ["src=", "href="] {
        for q in ["", "\"", "'"] {
            for scheme in ["http:", "https:", "//"] {
                let bad = format!("{attr}{q}{scheme}");
                assert!(!lower.contains(&bad), "external resource: {bad}");
            }
        }
    }
    let d = page_data(&page);
    let bound = d["max_points"].as_u64().unwrap() as usize;
    assert_eq!(bound, 8192);
    let slow_hz = report["speeds"]["shafts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["hz"].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min);
    let chans = report["channels"].as_array().unwrap();
    assert_eq!(d["channels"].as_array().unwrap().len(), chans.len());
    for (c, p) in chans.iter().zip(d["channels"].as_array().unwrap()) {
        assert_eq!(p["name"], c["name"]);
        let xs = |s: &serde_json::Value| -> Vec<f64> {
            s.as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap_or(f64::NAN))
                .collect()
        };
        let (wx, wy) = (xs(&p["wave"]["x"]), xs(&p["wave"]["y"]));
        let (fx, fy) = (xs(&p["spec"]["x"]), xs(&p["spec"]["y"]));
        for (x, y) in [(&wx, &wy), (&fx, &fy)] {
            assert!(x.len() == y.len() && x.len() <= bound && x.len() > 100);
        }
        // 5 revolutions of the slower shaft, to one sample
        let fs = c["sample_rate_hz"].as_f64().unwrap();
        let t_end = wx[wx.len() - 1] * 1e-3;
        assert!((t_end - 5.0 / slow_hz).abs() <= 1.5 / fs, "{t_end}");
        let df = c["spectrum"]["resolution_hz"].as_f64().unwrap();
        assert_eq!(p["spec"]["df"].as_f64().unwrap(), df);
        // the order amplitudes of the report are read off this spectrum:
        // its largest bin within one bin of the line, up to Hann's 1.42 dB
        // scalloping below the window-refined amplitude
        for o in c["orders"].as_array().unwrap().iter().take(3) {
            let (f, a) = (
                o["frequency_hz"].as_f64().unwrap(),
                o["amplitude"].as_f64().unwrap(),
            );
            let top = fx
                .iter()
                .zip(&fy)
                .filter(|(x, _)| (**x - f).abs() <= df * 1.000001)
                .map(|(_, y)| *y)
                .fold(f64::MIN, f64::max);
            assert!(
                top <= a * (1.0 + 1e-5) && top >= 0.849 * a,
                "{} {}: {top} vs {a}",
                c["name"],
                o["label"]
            );
        }
    }
}

/// `completions SHELL` gives a script the shell itself accepts (bash
/// registers a completion function for `rotordaq`), naming every
/// subcommand and option; `man` gives roff pages of the same definitions,
/// one per subcommand with `--dir`; a shell it does not know is an error
/// that lists the ones it does.
#[test]
fn completions_and_man_pages_come_from_the_argument_definitions() {
    let (ok, bash, err) = run(&["completions", "bash"]);
    assert!(ok, "{err}");
    for word in [
        "simulate",
        "analyze",
        "dataset",
        "configs",
        "--windows",
        "--units",
    ] {
        assert!(bash.contains(word), "bash completion lacks {word}");
    }
    let d = std::env::temp_dir().join(format!("rotordaq-cli-{}-shell", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let script = d.join("rotordaq.bash");
    std::fs::write(&script, &bash).unwrap();
    let o = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "source '{}' && complete -p rotordaq",
            script.display()
        ))
        .output()
        .unwrap();
    let reg = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && reg.contains("rotordaq"),
        "{reg} {}",
        String::from_utf8_lossy(&o.stderr)
    );
    for sh in ["zsh", "fish", "powershell", "elvish"] {
        let (ok, out, err) = run(&["completions", sh]);
        assert!(
            ok && out.contains("rotordaq") && out.contains("simulate"),
            "{sh}: {err}"
        );
    }
    let (ok, _, err) = run(&["completions", "tcsh"]);
    assert!(!ok && err.contains("bash") && err.contains("zsh"), "{err}");

    let (ok, page, err) = run(&["man"]);
    assert!(ok, "{err}");
    assert!(
        page.starts_with(".ie") || page.contains(".TH rotordaq"),
        "{}",
        &page[..200.min(page.len())]
    );
    assert!(page.contains("simulate") && page.contains("dataset"));
    let (ok, _, err) = run(&["man", "--dir", d.to_str().unwrap()]);
    assert!(ok, "{err}");
    for f in [
        "rotordaq.1",
        "rotordaq-simulate.1",
        "rotordaq-dataset.1",
        "rotordaq-analyze.1",
    ] {
        let t = std::fs::read_to_string(d.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(t.contains(".TH"), "{f}");
    }
    let sim = std::fs::read_to_string(d.join("rotordaq-simulate.1")).unwrap();
    assert!(sim.contains("duration"), "simulate page lacks --duration");
    let _ = std::fs::remove_dir_all(&d);
}
