//! `rotordaq configs list|show|copy` and `--config NAME` of an embedded
//! config, through the binary, run from directories that hold no configs
//! (as for a user without a checkout).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const CONFIGS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs");

/// A fresh empty directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-configs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs the binary in `dir`.
fn run_in(dir: &Path, args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    o
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Runs in `dir` and expects success; returns (stdout, stderr).
fn ok_in(dir: &Path, args: &[&str]) -> (String, String) {
    let o = run_in(dir, args);
    assert!(o.status.success(), "{args:?} failed: {}", text(&o.stderr));
    (text(&o.stdout), text(&o.stderr))
}

/// Runs in `dir` and expects failure; returns stderr, checked to be one
/// `error: ` line.
fn fails_in(dir: &Path, args: &[&str]) -> String {
    let o = run_in(dir, args);
    let err = text(&o.stderr);
    assert!(
        !o.status.success(),
        "{args:?} succeeded: {}",
        text(&o.stdout)
    );
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    err
}

/// The `.toml` files of `configs/` and `configs/sweeps/`, as names below
/// `configs/`, with the kind read from their keys (not from the binary).
fn shipped() -> Vec<(String, &'static str)> {
    let mut out = Vec::new();
    for sub in ["", "sweeps/"] {
        for e in std::fs::read_dir(Path::new(CONFIGS).join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_none_or(|x| x != "toml") {
                continue;
            }
            let t: toml::Table = std::fs::read_to_string(&p).unwrap().parse().unwrap();
            let kind = if t.contains_key("sweep") {
                "sweep"
            } else if t.contains_key("rig") {
                "run"
            } else if t.contains_key("gravity") {
                "rig"
            } else if t.contains_key("spectrum") {
                "diagnosis"
            } else {
                panic!("{}: of no known kind", p.display())
            };
            let name = format!("{sub}{}", p.file_name().unwrap().to_string_lossy());
            out.push((name, kind));
        }
    }
    out.sort();
    out
}

/// `list` names every shipped config once, with its kind and the start of
/// its first comment line.
#[test]
fn list_shows_every_config_file() {
    let dir = scratch("list");
    let (out, _) = ok_in(&dir, &["configs", "list"]);
    let files = shipped();
    assert!(files.len() >= 10, "{files:?}");
    assert_eq!(out.lines().count(), files.len() + 1, "{out}");
    for (name, kind) in &files {
        let rows: Vec<&str> = out
            .lines()
            .filter(|l| l.split_whitespace().next() == Some(name.as_str()))
            .collect();
        assert_eq!(rows.len(), 1, "{name} in:\n{out}");
        let cols: Vec<&str> = rows[0].split_whitespace().collect();
        assert_eq!(cols[1], *kind, "{}", rows[0]);
        // The description starts with the first words of the comment.
        let src = std::fs::read_to_string(Path::new(CONFIGS).join(name)).unwrap();
        let first: Vec<&str> = src
            .lines()
            .next()
            .unwrap()
            .trim_start_matches('#')
            .split_whitespace()
            .take(2)
            .collect();
        assert_eq!(&cols[2..4], &first[..], "{}", rows[0]);
        assert!(rows[0].len() <= 120, "row too long: {}", rows[0]);
    }
}

/// `show NAME` prints the shipped file byte for byte, with or without
/// `.toml`; the sweep also by its file name alone.
#[test]
fn show_round_trips_byte_identically() {
    let dir = scratch("show");
    for (name, _) in shipped() {
        let want = std::fs::read(Path::new(CONFIGS).join(&name)).unwrap();
        let o = run_in(&dir, &["configs", "show", &name]);
        assert!(o.status.success(), "{name}: {}", text(&o.stderr));
        assert_eq!(o.stdout, want, "{name}");
        let o = run_in(&dir, &["configs", "show", name.trim_end_matches(".toml")]);
        assert_eq!(o.stdout, want, "{name} without .toml");
    }
    let o = run_in(&dir, &["configs", "show", "reference_200"]);
    assert_eq!(
        o.stdout,
        std::fs::read(Path::new(CONFIGS).join("sweeps/reference_200.toml")).unwrap()
    );
}

/// `copy` writes the run and its rig; the copy loads as a normal file and
/// gives the same modes as the embedded config; a second copy is refused
/// (nothing changed) unless `--force`.
#[test]
fn copy_writes_run_and_rig_that_load_from_disk() {
    let dir = scratch("copy");
    let (out, _) = ok_in(&dir, &["configs", "copy", "paper_case1_runup", "mine"]);
    assert_eq!(out.lines().count(), 2, "{out}");
    for f in ["paper_case1_runup.toml", "reference_rig_sfd.toml"] {
        assert_eq!(
            std::fs::read(dir.join("mine").join(f)).unwrap(),
            std::fs::read(Path::new(CONFIGS).join(f)).unwrap(),
            "{f}"
        );
    }
    let modes = |cfg: &str| -> serde_json::Value {
        let (out, err) = ok_in(&dir, &["modes", "--config", cfg, "--count", "4", "--json"]);
        if !cfg.contains('/') || cfg.starts_with('<') {
            assert!(err.contains("config: embedded"), "{err}");
        }
        serde_json::from_str(&out).unwrap()
    };
    let disk = modes("mine/paper_case1_runup.toml");
    let emb = modes("paper_case1_runup.toml");
    assert_eq!(disk["config"], "mine/paper_case1_runup.toml");
    assert_eq!(emb["config"], "<embedded>/paper_case1_runup.toml");
    assert_eq!(disk["modes"], emb["modes"]);
    // The squeeze-film rig, not the reference rig: its first mode is damped
    // well above the reference rig's 0.135 %.
    let z = disk["modes"][0]["damping_ratio"].as_f64().unwrap();
    assert!(z > 0.01, "damping ratio {z}");

    // Refused, and the edited file kept.
    let run = dir.join("mine/paper_case1_runup.toml");
    std::fs::write(&run, "# edited\n").unwrap();
    let err = fails_in(&dir, &["configs", "copy", "paper_case1_runup", "mine"]);
    assert!(
        err.contains("already exist") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&run).unwrap(), "# edited\n");
    ok_in(
        &dir,
        &["configs", "copy", "paper_case1_runup", "mine", "--force"],
    );
    assert_eq!(
        std::fs::read(&run).unwrap(),
        std::fs::read(Path::new(CONFIGS).join("paper_case1_runup.toml")).unwrap()
    );

    // A run on the copy simulates.
    ok_in(
        &dir,
        &[
            "simulate",
            "--config",
            "mine/paper_case1_runup.toml",
            "--duration",
            "0.05",
            "--run-in",
            "0.01",
            "--out",
            "copy.mcap",
        ],
    );
    assert!(dir.join("copy.mcap").is_file());
}

/// A sweep copies with its base run and rig at their places below
/// `configs/`, and loads from there; by name it loads embedded.
#[test]
fn sweep_copies_and_loads_by_name() {
    let dir = scratch("sweep");
    ok_in(&dir, &["configs", "copy", "reference_200", "d"]);
    for f in [
        "sweeps/reference_200.toml",
        "paper_case1_loose.toml",
        "reference_rig.toml",
    ] {
        assert!(dir.join("d").join(f).is_file(), "{f}");
    }
    let (disk, _) = ok_in(
        &dir,
        &["dataset", "d/sweeps/reference_200.toml", "--dry-run"],
    );
    let (emb, err) = ok_in(&dir, &["dataset", "reference_200", "--dry-run"]);
    assert!(
        err.contains("config: embedded sweeps/reference_200.toml"),
        "{err}"
    );
    assert!(
        disk.starts_with("d/sweeps/reference_200.toml: 200 runs"),
        "{disk}"
    );
    assert!(
        emb.starts_with("<embedded>/sweeps/reference_200.toml: 200 runs"),
        "{emb}"
    );
    // The same plan: run ids, splits and drawn parameters.
    assert_eq!(
        disk.lines().skip(1).collect::<Vec<_>>(),
        emb.lines().skip(1).collect::<Vec<_>>()
    );
    assert_eq!(emb.lines().count(), 201);
}

/// `--config paper_case1_normal.toml` with no such file simulates the
/// embedded normal case and says so; the log records it.
#[test]
fn embedded_name_simulates_the_normal_case() {
    let dir = scratch("normal");
    for cfg in [
        "paper_case1_normal.toml",
        "paper_case1_normal",
        "<embedded>/paper_case1_normal.toml",
    ] {
        let (out, err) = ok_in(
            &dir,
            &[
                "simulate",
                "--config",
                cfg,
                "--duration",
                "0.05",
                "--run-in",
                "0.01",
                "--out",
                "n.mcap",
            ],
        );
        assert!(
            err.contains("config: embedded paper_case1_normal.toml"),
            "{cfg}: {err}"
        );
        assert!(
            out.starts_with("rotordaq simulate: paper case 1, normal"),
            "{out}"
        );
        let rec = rotordaq::recording::Recording::open(&dir.join("n.mcap")).unwrap();
        let run = &rec.metadata["run"];
        assert_eq!(run["config_file"], "<embedded>/paper_case1_normal.toml");
        assert!(
            run["fault_state"].starts_with("normal"),
            "{}",
            run["fault_state"]
        );
    }
    // The default is the loose case.
    ok_in(
        &dir,
        &[
            "simulate",
            "--duration",
            "0.05",
            "--run-in",
            "0.01",
            "--out",
            "l.mcap",
        ],
    );
    let rec = rotordaq::recording::Recording::open(&dir.join("l.mcap")).unwrap();
    assert!(rec.metadata["run"]["fault_state"].starts_with("loose"));
}

/// Unknown names fail with exit 1, one line naming the argument and listing
/// the embedded names; nothing is written.
#[test]
fn unknown_names_list_the_embedded_ones() {
    let dir = scratch("unknown");
    let runs: Vec<String> = shipped()
        .into_iter()
        .filter(|(_, k)| *k == "run")
        .map(|(n, _)| n)
        .collect();
    let err = fails_in(&dir, &["modes", "--config", "paper_case9.toml"]);
    assert!(err.contains("paper_case9.toml: cannot read"), "{err}");
    for r in &runs {
        assert!(err.contains(r.as_str()), "{r} not listed: {err}");
    }
    assert!(err.contains("rotordaq configs list"), "{err}");
    // A rig is not a run.
    let err = fails_in(
        &dir,
        &[
            "simulate",
            "--config",
            "reference_rig.toml",
            "--out",
            "x.mcap",
        ],
    );
    assert!(err.contains("is a rig config, not a run config"), "{err}");
    assert!(!dir.join("x.mcap").exists());
    for args in [
        &["configs", "show", "nope"][..],
        &["configs", "copy", "nope", "out"],
        &["dataset", "nope.toml", "--dry-run"],
        &["analyze", "x.mcap", "--config", "nope.toml"],
    ] {
        let err = fails_in(&dir, args);
        assert!(err.contains("nope"), "{args:?}: {err}");
        assert!(err.contains("configs list"), "{args:?}: {err}");
    }
    let err = fails_in(&dir, &["configs", "show", "nope"]);
    for (n, _) in shipped() {
        assert!(err.contains(n.as_str()), "{n} not listed: {err}");
    }
    assert!(!dir.join("out").exists());
    std::fs::write(dir.join("afile"), "x").unwrap();
    let err = fails_in(&dir, &["configs", "copy", "paper_case1_normal", "afile"]);
    assert!(
        err.contains("afile: exists and is not a directory"),
        "{err}"
    );
}

/// A file on disk of an embedded name wins over the embedded one.
#[test]
fn file_on_disk_wins() {
    let dir = scratch("disk");
    ok_in(&dir, &["configs", "copy", "paper_case1_normal", "."]);
    let p = dir.join("paper_case1_normal.toml");
    let t = std::fs::read_to_string(&p).unwrap();
    assert!(t.contains("inner = 4200.0"));
    std::fs::write(&p, t.replacen("inner = 4200.0", "inner = 3000.0", 1)).unwrap();
    let (out, err) = ok_in(
        &dir,
        &["modes", "--config", "paper_case1_normal.toml", "--json"],
    );
    assert!(!err.contains("embedded"), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["config"], "paper_case1_normal.toml");
    assert_eq!(v["speeds_rpm"]["inner"], 3000.0);
    let (out, _) = ok_in(
        &dir,
        &[
            "modes",
            "--config",
            "<embedded>/paper_case1_normal.toml",
            "--json",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["speeds_rpm"]["inner"], 4200.0);
}

/// The embedded analyzer thresholds by name are the default ones: the same
/// report, byte for byte.
#[test]
fn diagnosis_by_name_is_the_default() {
    let dir = scratch("diag");
    ok_in(
        &dir,
        &[
            "simulate",
            "--duration",
            "0.2",
            "--run-in",
            "0.05",
            "--out",
            "r.mcap",
        ],
    );
    let (a, _) = ok_in(&dir, &["analyze", "r.mcap", "--json", "-"]);
    let (b, err) = ok_in(
        &dir,
        &[
            "analyze",
            "r.mcap",
            "--config",
            "diagnosis.toml",
            "--json",
            "-",
        ],
    );
    assert!(err.contains("config: embedded diagnosis.toml"), "{err}");
    assert_eq!(a, b);
}

/// A run or sweep on disk may name an embedded rig or base run as
/// `<embedded>/NAME`, from any directory.
#[test]
fn files_on_disk_may_name_embedded_ones() {
    let dir = scratch("refs");
    let run = std::fs::read_to_string(Path::new(CONFIGS).join("paper_case1_normal.toml")).unwrap();
    assert!(run.contains("rig = \"reference_rig.toml\""));
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    std::fs::write(
        dir.join("sub/run.toml"),
        run.replacen(
            "rig = \"reference_rig.toml\"",
            "rig = \"<embedded>/reference_rig.toml\"",
            1,
        ),
    )
    .unwrap();
    let modes = |cfg: &str| -> serde_json::Value {
        let (out, _) = ok_in(&dir, &["modes", "--config", cfg, "--count", "4", "--json"]);
        serde_json::from_str(&out).unwrap()
    };
    assert_eq!(
        modes("sub/run.toml")["modes"],
        modes("paper_case1_normal")["modes"]
    );

    let sweep =
        std::fs::read_to_string(Path::new(CONFIGS).join("sweeps/reference_200.toml")).unwrap();
    assert!(sweep.contains("base = \"../paper_case1_loose.toml\""));
    std::fs::write(
        dir.join("sub/sweep.toml"),
        sweep.replacen(
            "base = \"../paper_case1_loose.toml\"",
            "base = \"<embedded>/paper_case1_loose.toml\"",
            1,
        ),
    )
    .unwrap();
    let (a, _) = ok_in(&dir, &["dataset", "sub/sweep.toml", "--dry-run"]);
    let (b, _) = ok_in(&dir, &["dataset", "reference_200", "--dry-run"]);
    assert_eq!(
        a.lines().skip(1).collect::<Vec<_>>(),
        b.lines().skip(1).collect::<Vec<_>>()
    );
}
