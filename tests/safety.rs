//! File-system safety of the commands: outputs that are inputs, paths read
//! from files that leave their directory, CSV names that break a header,
//! concurrent writers of one output, leftovers of killed runs and disk-full
//! messages.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test (`ROTORDAQ_TEST_BIN` runs these tests against
/// another build, e.g. the code before a fix).
fn bin() -> PathBuf {
    std::env::var_os("ROTORDAQ_TEST_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_rotordaq")))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-safety-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(bin())
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn simulate(dir: &Path, out: &str) {
    let o = run(
        dir,
        &[
            "simulate",
            "--duration",
            "0.05",
            "--run-in",
            "0.02",
            "--out",
            out,
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Every command refuses an output that is one of its inputs (by identity:
/// the same name, `./NAME` or a symlink), exits non-zero, names both
/// paths, and leaves the input as it was.
#[test]
fn an_output_that_is_an_input_is_refused() {
    let d = tmpdir("same");
    simulate(&d, "a.mcap");
    simulate(&d, "b.mcap");
    std::fs::write(
        d.join("a.csv"),
        "time (s),x (V)\n0,1\n0.001,2\n0.002,3\n0.003,4\n",
    )
    .unwrap();
    base_run(&d);
    #[cfg(unix)]
    std::os::unix::fs::symlink("a.mcap", d.join("link.mcap")).unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["import", "a.csv", "-o", "a.csv"], "a.csv"),
        (vec!["import", "a.csv", "-o", "./a.csv"], "a.csv"),
        (
            vec!["export", "a.mcap", "--format", "csv", "-o", "a.mcap"],
            "a.mcap",
        ),
        (
            vec!["export", "a.mcap", "--format", "wav", "-o", "link.mcap"],
            "a.mcap",
        ),
        (vec!["analyze", "a.mcap", "--json", "a.mcap"], "a.mcap"),
        (vec!["analyze", "a.mcap", "--html", "./a.mcap"], "a.mcap"),
        (
            vec![
                "analyze",
                "a.mcap",
                "--baseline",
                "b.mcap",
                "--json",
                "b.mcap",
            ],
            "b.mcap",
        ),
        (
            vec!["compare", "a.mcap", "b.mcap", "--json", "a.mcap"],
            "a.mcap",
        ),
        (
            vec!["compare", "a.mcap", "b.mcap", "--html", "b.mcap"],
            "b.mcap",
        ),
        (
            vec![
                "simulate",
                "--config",
                "run.toml",
                "--duration",
                "0.02",
                "--out",
                "run.toml",
            ],
            "run.toml",
        ),
    ];
    for (args, victim) in cases {
        let before = std::fs::read(d.join(victim)).unwrap();
        let o = run(&d, &args);
        let e = stderr(&o);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(
            e.contains("is the same file as") && e.contains("nothing written"),
            "{args:?}: {e}"
        );
        assert_eq!(
            std::fs::read(d.join(victim)).unwrap(),
            before,
            "{args:?} changed {victim}"
        );
    }
    // A dataset whose output directory holds the sweep file as its plan.
    let out = d.join("ds");
    std::fs::create_dir_all(&out).unwrap();
    let sweep = format!(
        "[sweep]\nbase = \"{}\"\nsamples = 1\n[set]\n\"run.solver.duration\" = 0.02\n\
         \"run.solver.run_in\" = 0.01\n",
        d.join("run.toml").display()
    );
    std::fs::write(out.join("manifest.csv"), &sweep).unwrap();
    let o = run(&d, &["dataset", "ds/manifest.csv", "-o", "ds"]);
    assert!(!o.status.success(), "dataset succeeded");
    assert!(
        stderr(&o).contains("refusing to overwrite"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read_to_string(out.join("manifest.csv")).unwrap(),
        sweep
    );
    // An output that does not exist yet is fine.
    let o = run(
        &d,
        &["export", "a.mcap", "--format", "csv", "-o", "new.csv"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
}

fn base_run(d: &Path) -> PathBuf {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let p = d.join("run.toml");
    std::fs::write(
        &p,
        std::fs::read_to_string(repo.join("configs/paper_case1_loose.toml"))
            .unwrap()
            .replace(
                "\"reference_rig.toml\"",
                &format!("\"{}\"", repo.join("configs/reference_rig.toml").display()),
            ),
    )
    .unwrap();
    p
}

/// `dataset merge` takes every path of a shard's manifest as a plain
/// relative path inside that shard: `..`, absolute paths and symlinks that
/// lead out are refused, naming the manifest, its line and the path, and
/// nothing outside the output is written. The import mapping's
/// `[source] device` (part of every topic) is a plain name too.
#[test]
fn manifest_paths_and_device_names_stay_inside() {
    let d = tmpdir("escape");
    let run_toml = base_run(&d);
    let sweep = d.join("sweep.toml");
    std::fs::write(
        &sweep,
        format!(
            "[sweep]\nbase = \"{}\"\nsamples = 2\n[set]\n\"run.solver.duration\" = 0.02\n\
             \"run.solver.run_in\" = 0.01\n",
            run_toml.display()
        ),
    )
    .unwrap();
    let shard = d.join("s");
    let o = run(&d, &["dataset", "sweep.toml", "-o", "s", "--jobs", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let man = shard.join("manifest.jsonl");
    let good = std::fs::read_to_string(&man).unwrap();
    // The file a row points to, outside the shard, and the file outside
    // the merge's output that `../victim.txt` would overwrite.
    std::fs::write(d.join("victim.txt"), "attacker's bytes").unwrap();
    std::fs::create_dir_all(d.join("o")).unwrap();
    std::fs::write(d.join("o/victim.txt"), "precious").unwrap();
    let sha = rotordaq::dataset::hash::file_sha256(&d.join("victim.txt")).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(&d, shard.join("up")).unwrap();
    for bad in [
        "../victim.txt",
        "runs/../../victim.txt",
        d.join("victim.txt").to_str().unwrap(),
        "up/victim.txt",
    ] {
        let mut lines: Vec<serde_json::Value> = good
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        lines[1]["path"] = bad.into();
        lines[1]["sha256"] = sha.clone().into();
        let text: String = lines.iter().map(|v| format!("{v}\n")).collect();
        std::fs::write(&man, text).unwrap();
        let _ = std::fs::remove_dir_all(d.join("o/m"));
        let o = run(&d, &["dataset", "merge", "s", "-o", "o/m"]);
        let e = stderr(&o);
        assert!(!o.status.success(), "merge with path {bad} succeeded");
        assert!(
            e.contains("manifest.jsonl line 2") && e.contains(&format!("path `{bad}`")),
            "{bad}: {e}"
        );
        assert_eq!(
            std::fs::read_to_string(d.join("o/victim.txt")).unwrap(),
            "precious"
        );
        assert!(!d.join("o/m/victim.txt").exists());
    }
    std::fs::write(&man, &good).unwrap();
    let o = run(&d, &["dataset", "merge", "s", "-o", "o/m"]);
    assert!(o.status.success(), "{}", stderr(&o));

    // The mapping's device.
    std::fs::write(d.join("a.csv"), "time,x\n0,1\n0.001,2\n0.002,3\n").unwrap();
    for dev in ["../../x", "a/b", ".hidden", ""] {
        std::fs::write(
            d.join("map.toml"),
            format!("[source]\ndevice = \"{dev}\"\n"),
        )
        .unwrap();
        let o = run(
            &d,
            &["import", "a.csv", "--map", "map.toml", "-o", "a.mcap"],
        );
        let e = stderr(&o);
        assert!(!o.status.success(), "device `{dev}` accepted");
        assert!(
            e.contains("map.toml") && e.contains("source.device"),
            "{dev}: {e}"
        );
        assert!(!d.join("a.mcap").exists());
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// `export --format csv` quotes channel names per RFC 4180 and puts a `'`
/// before a leading formula character; `import` reads such a header back
/// to the same names.
#[test]
fn exported_csv_names_are_quoted_and_import_back() {
    let d = tmpdir("csvnames");
    let run_toml = base_run(&d);
    let mut text = std::fs::read_to_string(&run_toml).unwrap();
    let names = [
        "a,b \"q\"",
        "=HYPERLINK(1)",
        "two\nlines",
        "-x",
        "@y",
        "'+z",
    ];
    for (k, n) in names.iter().enumerate() {
        text.push_str(&format!(
            "\n[[daq.sensors]]\nname = {}\nkind = \"proximity\"\nnode = {}\nangle_deg = {}\n",
            toml_str(n),
            13 + k % 2,
            90 * (k / 2)
        ));
    }
    std::fs::write(&run_toml, text).unwrap();
    let o = run(
        &d,
        &[
            "simulate",
            "--config",
            "run.toml",
            "--duration",
            "0.03",
            "--run-in",
            "0.01",
            "--out",
            "w.mcap",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&d, &["export", "w.mcap", "--format", "csv", "-o", "w.csv"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(d.join("w.csv")).unwrap();
    let header = &csv[..csv.find("\n0.000000000,").unwrap()];
    for cell in header.split([',', '\n']) {
        assert!(
            !cell.starts_with(['=', '+', '-', '@']),
            "formula cell `{cell}` in {csv:.300}"
        );
    }
    let o = run(&d, &["import", "w.csv", "-o", "back.mcap"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&d, &["info", "back.mcap", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let text = info.to_string();
    for n in names {
        // import's rule for names in topics: whitespace and `/` become `_`
        let n: String = n
            .chars()
            .map(|c| {
                if c.is_whitespace() || c == '/' {
                    '_'
                } else {
                    c
                }
            })
            .collect();
        let quoted = serde_json::Value::from(n.as_str()).to_string();
        assert!(
            text.contains(&format!("\"name\":{quoted}")),
            "{n} lost: {text:.2000}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

fn toml_str(s: &str) -> String {
    serde_json::Value::from(s).to_string()
}

/// Two `simulate` runs writing the same `--out` at once: the second is
/// refused with a clear message, or both finish; either way the file is one
/// complete run, byte for byte the file that run writes alone.
#[test]
fn concurrent_simulates_of_one_output_leave_one_complete_run() {
    let d = tmpdir("concurrent");
    let args = |seed: &str, out: &str| -> Vec<String> {
        [
            "simulate",
            "--duration",
            "0.4",
            "--run-in",
            "0.02",
            "--seed",
            seed,
            "--out",
            out,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    for (seed, out) in [("1", "solo1.mcap"), ("2", "solo2.mcap")] {
        let o = run(
            &d,
            &args(seed, out)
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let solo: Vec<Vec<u8>> = ["solo1.mcap", "solo2.mcap"]
        .iter()
        .map(|f| std::fs::read(d.join(f)).unwrap())
        .collect();
    assert_ne!(solo[0], solo[1]);
    for round in 0..3 {
        let _ = std::fs::remove_file(d.join("same.mcap"));
        let kids: Vec<std::process::Child> = ["1", "2"]
            .iter()
            .map(|seed| {
                Command::new(bin())
                    .current_dir(&d)
                    .args(args(seed, "same.mcap"))
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        let outs: Vec<Output> = kids
            .into_iter()
            .map(|k| k.wait_with_output().unwrap())
            .collect();
        let ok = outs.iter().filter(|o| o.status.success()).count();
        assert!(ok >= 1, "round {round}: both failed");
        for o in outs.iter().filter(|o| !o.status.success()) {
            assert!(
                stderr(o).contains("another rotordaq process is writing"),
                "round {round}: {}",
                stderr(o)
            );
        }
        let got = std::fs::read(d.join("same.mcap")).unwrap();
        assert!(
            got == solo[0] || got == solo[1],
            "round {round}: the file is neither run ({} bytes; solo {} and {})",
            got.len(),
            solo[0].len(),
            solo[1].len()
        );
        let left: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(left.is_empty(), "round {round}: leftovers {left:?}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Leftovers and disk-full: a killed import's `.NAME.PID.partial` (its
/// process gone) is removed by the next import of the same output, one of a
/// live process is not; a disk-full write error names the file and says
/// "disk full (ENOSPC)" and counts as an I/O failure; in a dataset an I/O
/// failure is retried on resume, a run failure is kept.
#[test]
fn stale_partials_disk_full_and_io_failures_on_resume() {
    let d = tmpdir("leftovers");
    std::fs::write(d.join("a.csv"), "time,x\n0,1\n0.001,2\n0.002,3\n").unwrap();
    let dead = d.join(".a.mcap.2147483000.partial");
    let live = d.join(format!(".a.mcap.{}.partial", std::process::id()));
    let other = d.join(".b.mcap.2147483000.partial");
    for p in [&dead, &live, &other] {
        std::fs::write(p, vec![0u8; 1000]).unwrap();
    }
    let o = run(&d, &["import", "a.csv", "-o", "a.mcap"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!dead.exists(), "stale partial of a dead process left");
    assert!(live.exists() && other.exists());
    // export: the same temporaries, per process, cleaned up the same way
    let stale = d.join(".b.csv.2147483000.partial");
    let kept = d.join(".c.csv.2147483000.partial");
    for p in [&stale, &kept] {
        std::fs::write(p, b"x").unwrap();
    }
    let o = run(&d, &["export", "a.mcap", "--format", "csv", "-o", "b.csv"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stale.exists() && d.join("b.csv").exists());
    let partials: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".partial") && n.contains(".csv."))
        .collect();
    assert_eq!(partials, vec![".c.csv.2147483000.partial".to_string()]);

    // Disk full, injected.
    use rotordaq::pipeline::PipelineError;
    use rotordaq::record::RecordError;
    let e = PipelineError::Record(RecordError::Io {
        path: PathBuf::from("/data/x.mcap"),
        source: std::io::Error::from_raw_os_error(28),
    });
    let text = e.to_string();
    assert!(
        text.starts_with("/data/x.mcap: disk full (ENOSPC)"),
        "{text}"
    );
    assert_eq!(rotordaq::dataset::runner::failure_kind(&e), "io");
    let e = PipelineError::Run(rotordaq::solver::transient::RunError::Output(text));
    assert_eq!(rotordaq::dataset::runner::failure_kind(&e), "io");

    // Resume: the I/O failure is redone, the run failure kept.
    let run_toml = base_run(&d);
    std::fs::write(
        d.join("sweep.toml"),
        format!(
            "[sweep]\nbase = \"{}\"\nsamples = 2\n[set]\n\"run.solver.duration\" = 0.02\n\
             \"run.solver.run_in\" = 0.01\n",
            run_toml.display()
        ),
    )
    .unwrap();
    let o = run(&d, &["dataset", "sweep.toml", "-o", "ds", "--jobs", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let man = d.join("ds/manifest.jsonl");
    let mut rows: Vec<serde_json::Value> = std::fs::read_to_string(&man)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for (r, kind) in rows.iter_mut().zip(["io", "model"]) {
        r["status"] = "failed".into();
        r["failure"] = kind.into();
        r["error"] = "x: disk full (ENOSPC)".into();
        r["path"] = "".into();
        r["sha256"] = "".into();
    }
    let text: String = rows.iter().map(|v| format!("{v}\n")).collect();
    std::fs::write(&man, text).unwrap();
    let o = run(&d, &["dataset", "sweep.toml", "-o", "ds", "--jobs", "1"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        out.contains("1 done now, 1 already done, 1 redone; 1 failed"),
        "{out}{}",
        stderr(&o)
    );
    let _ = std::fs::remove_dir_all(&d);
}
