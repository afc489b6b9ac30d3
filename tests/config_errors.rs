//! Bad input: one clear error naming the file, the key (with its line) and
//! what was expected; a non-zero exit; no panic. One test per class.

use std::path::PathBuf;
use std::process::Command;

const RIG: &str = include_str!("../configs/reference_rig.toml");
const RUN: &str = include_str!("../configs/paper_case1_loose.toml");

/// Writes a rig (the reference rig with `from` replaced by `to`) and a run
/// naming it into a fresh folder; returns the run path.
fn write_case(
    name: &str,
    rig_edit: Option<(&str, &str)>,
    run_edit: Option<(&str, &str)>,
) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rotordaq-cfg-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut rig = RIG.to_string();
    if let Some((a, b)) = rig_edit {
        assert!(rig.contains(a), "test setup: `{a}` not in the rig");
        rig = rig.replacen(a, b, 1);
    }
    let mut run = RUN.to_string();
    if let Some((a, b)) = run_edit {
        assert!(run.contains(a), "test setup: `{a}` not in the run");
        run = run.replacen(a, b, 1);
    }
    std::fs::write(dir.join("reference_rig.toml"), rig).unwrap();
    let p = dir.join("run.toml");
    std::fs::write(&p, run).unwrap();
    p
}

/// Runs `rotordaq modes --config RUN` and returns (exit code, stderr).
fn modes(run: &PathBuf) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .args(["modes", "--config"])
        .arg(run)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("panicked"), "panic: {err}");
    (out.status.code().unwrap_or(-1), err)
}

/// Asserts a failure whose message names the file, a line, and the given
/// fragments (key and expectation).
fn expect_error(run: &PathBuf, file: &str, line: usize, fragments: &[&str]) {
    let (code, err) = modes(run);
    assert_ne!(code, 0, "expected failure, stderr: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(
        err.contains(&format!("{file}:{line}:")),
        "no `{file}:{line}:` in: {err}"
    );
    for f in fragments {
        assert!(err.contains(f), "no `{f}` in: {err}");
    }
    assert_eq!(err.trim_end().lines().count(), 1, "one clear line: {err}");
}

fn line_of(text: &str, needle: &str, nth: usize) -> usize {
    let mut count = 0;
    for (i, l) in text.lines().enumerate() {
        if l.contains(needle) {
            if count == nth {
                return i + 1;
            }
            count += 1;
        }
    }
    panic!("`{needle}` not found");
}

#[test]
fn unknown_key_in_rig() {
    let run = write_case("unknown", Some(("mass = 3.0 ", "masss = 3.0 ")), None);
    let line = line_of(RIG, "mass = 3.0 ", 0);
    expect_error(
        &run,
        "reference_rig.toml",
        line,
        &["unknown field `masss`", "expected"],
    );
}

#[test]
fn unknown_key_in_run() {
    let run = write_case("unknown-run", None, Some(("run_in = 1.0", "runin = 1.0")));
    let line = line_of(RUN, "run_in = 1.0", 0);
    expect_error(&run, "run.toml", line, &["unknown field `runin`"]);
}

#[test]
fn disk_on_missing_node() {
    let run = write_case("missing-node", Some(("node = 3\n", "node = 33\n")), None);
    let line = line_of(RIG, "node = 3", 0);
    expect_error(
        &run,
        "reference_rig.toml",
        line,
        &["disks[0].node", "found 33"],
    );
}

#[test]
fn duplicate_node_across_shafts() {
    let run = write_case(
        "dup-node",
        Some(("nodes = [14, 15, 16", "nodes = [13, 15, 16")),
        None,
    );
    let line = line_of(RIG, "nodes = [14, 15, 16", 0);
    expect_error(
        &run,
        "reference_rig.toml",
        line,
        &[
            "shafts[1].nodes[0]",
            "node 13 already belongs to shaft `inner`",
        ],
    );
}

#[test]
fn non_positive_mass() {
    let run = write_case("mass", Some(("mass = 2.5\n", "mass = -2.5\n")), None);
    let line = line_of(RIG, "mass = 2.5", 0);
    expect_error(
        &run,
        "reference_rig.toml",
        line,
        &["disks[2].mass", "positive mass"],
    );
}

#[test]
fn non_positive_element_length() {
    let run = write_case("length", Some(("0.35, 0.40", "0.35, 0.35")), None);
    let line = line_of(RIG, "0.35, 0.40", 0);
    expect_error(
        &run,
        "reference_rig.toml",
        line,
        &["shafts[1].z[2]", "strictly increasing"],
    );
}

#[test]
fn non_positive_stiffness() {
    let run = write_case("stiffness", Some(("kxx = 1e7", "kxx = 0.0")), None);
    let line = line_of(RIG, "kxx = 1e7", 0);
    expect_error(
        &run,
        "reference_rig.toml",
        line,
        &["bearings[2].kxx", "positive stiffness"],
    );
}

#[test]
fn negative_gap() {
    let run = write_case("gap", Some(("gap = 1e-4 ", "gap = -1e-4 ")), None);
    let line = line_of(RIG, "gap = 1e-4 ", 0);
    expect_error(
        &run,
        "reference_rig.toml",
        line,
        &["pedestals[0].loosened.gap", "non-negative bolt-cap gap"],
    );
}

#[test]
fn negative_gap_override_in_run() {
    let run = write_case(
        "gap-run",
        None,
        Some(("loose_side = \"B\"", "loose_side = \"B\"\ngap = -1.0")),
    );
    let line = line_of(RUN, "loose_side", 0) + 1;
    expect_error(&run, "run.toml", line, &["fault.gap"]);
}

#[test]
fn restitution_outside_unit_interval() {
    let run = write_case(
        "restitution",
        Some(("restitution = 0.6", "restitution = 1.2")),
        None,
    );
    let line = line_of(RIG, "restitution = 0.6", 0);
    expect_error(
        &run,
        "reference_rig.toml",
        line,
        &["pedestals[0].loosened.restitution", "[0, 1]", "found 1.2"],
    );
}

#[test]
fn bearing_to_missing_node() {
    let run = write_case(
        "bearing-node",
        Some(("to = \"node:20\"", "to = \"node:21\"")),
        None,
    );
    let line = line_of(RIG, "to = \"node:20\"", 0);
    expect_error(
        &run,
        "reference_rig.toml",
        line,
        &["bearings[2].to", "found 21"],
    );
}

#[test]
fn bearing_on_missing_node() {
    let run = write_case(
        "bearing-own-node",
        Some(("node = 14\n", "node = 99\n")),
        None,
    );
    let line = line_of(RIG, "node = 14", 0);
    expect_error(
        &run,
        "reference_rig.toml",
        line,
        &["bearings[1].node", "found 99"],
    );
}

#[test]
fn time_step_that_cannot_resolve_contact() {
    let run = write_case("dt", None, Some(("dt = 1e-5 ", "dt = 1e-4 ")));
    let line = line_of(RUN, "dt = 1e-5 ", 0);
    expect_error(&run, "run.toml", line, &["solver.dt", "10 to 26 kHz"]);
}

#[test]
fn missing_rig_file() {
    let run = write_case(
        "no-rig",
        None,
        Some(("rig = \"reference_rig.toml\"", "rig = \"nope.toml\"")),
    );
    let (code, err) = modes(&run);
    assert_ne!(code, 0);
    assert!(
        err.contains("nope.toml") && err.contains("cannot read"),
        "{err}"
    );
}

#[test]
fn malformed_toml() {
    let run = write_case("syntax", Some(("mass = 3.0 ", "mass = = 3.0 ")), None);
    let (code, err) = modes(&run);
    assert_ne!(code, 0);
    let line = line_of(RIG, "mass = 3.0 ", 0);
    assert!(
        err.contains(&format!("reference_rig.toml:{line}:")),
        "{err}"
    );
}

/// `start_time` not in the RFC 3339 UTC form: the error names the key, its
/// line, the accepted form and the value; `simulate` writes no file.
#[test]
fn start_time_not_rfc3339_utc() {
    for (value, why) in [
        ("2026-01-01T00:00:00+02:00", "offset `+02:00` is not UTC"),
        ("2026-01-01 00:00:00", "expected `T` at character 11"),
        ("2023-02-29T00:00:00Z", "day 29 of 2023-02"),
        ("1969-12-31T23:59:59Z", "year 1969"),
    ] {
        let run = write_case(
            "start-time",
            None,
            Some((
                "seed = 1\n",
                &format!("seed = 1\nstart_time = \"{value}\"\n"),
            )),
        );
        let line = line_of(RUN, "seed = 1", 0) + 1;
        expect_error(
            &run,
            "run.toml",
            line,
            &[
                "key `start_time`",
                "RFC 3339 UTC timestamp",
                "e.g. `2026-01-01T00:00:00Z`",
                why,
                &format!("found `{value}`"),
            ],
        );
        let out = run.with_file_name("out.mcap");
        let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
            .args(["simulate", "--duration", "0.1", "--config"])
            .arg(&run)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && err.contains("key `start_time`"),
            "{err}"
        );
        assert!(
            !out.exists(),
            "simulate wrote {} for a bad start_time",
            out.display()
        );
    }
}
