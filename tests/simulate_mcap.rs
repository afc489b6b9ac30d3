//! `rotordaq simulate` records MCAP: a generic Python client reads it, runs
//! are reproducible, a killed recording keeps its data, bad DAQ input fails
//! before any simulation, and the file stays small.

use rotordaq::recording::Recording;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rotordaq"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-sim-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A run of the reference rig (case 1, loose) with a custom `[daq]` and
/// duration, written next to a copy of the rig.
fn write_run(dir: &Path, duration: f64, daq: &str) -> PathBuf {
    write_case(
        dir,
        include_str!("../configs/paper_case1_loose.toml"),
        duration,
        daq,
    )
}

fn write_case(dir: &Path, case: &str, duration: f64, daq: &str) -> PathBuf {
    std::fs::write(
        dir.join("reference_rig.toml"),
        include_str!("../configs/reference_rig.toml"),
    )
    .unwrap();
    let run = case
        .replace("duration = 10.0", &format!("duration = {duration}"))
        .replace("run_in = 1.0", "run_in = 0.2");
    let p = dir.join("run.toml");
    std::fs::write(&p, format!("{run}\n{daq}\n")).unwrap();
    p
}

fn simulate(run: &Path, out: &Path, extra: &[&str]) -> String {
    let o = bin()
        .args(["simulate", "--config"])
        .arg(run)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "simulate failed: {err}");
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// The Python interpreter of the interop virtual environment (`.ci/run`
/// creates it and sets `ROTORDAQ_PYTHON`). Under CI its absence is an error.
fn python() -> Option<String> {
    match std::env::var("ROTORDAQ_PYTHON") {
        Ok(p) => Some(p),
        Err(_) if std::env::var_os("CI").is_some() => {
            panic!("CI: ROTORDAQ_PYTHON must point to the interop venv's python")
        }
        Err(_) => {
            eprintln!("ROTORDAQ_PYTHON not set: the Python interop check is skipped outside CI");
            None
        }
    }
}

/// PyPI's `mcap` + `mcap-protobuf-support` decode our file from the schema
/// stored in it alone; the displacement they compute from the ADC codes
/// matches the ground truth within the quantization (noise off) and within
/// quantization plus noise (noise on). The normal case is used: its motion
/// lies inside the anti-alias passband, whereas the impacts of the loose case
/// put content above the filter corner into the truth that the acquisition
/// rightly removes.
#[test]
fn python_mcap_client_decodes_and_matches_truth() {
    let Some(py) = python() else { return };
    let dir = tmpdir("interop");
    // DC coupling so that absolute displacement is recorded; 20 V range for
    // the -10 V gap voltage
    for (noise, label) in [(false, "quiet"), (true, "noisy")] {
        let daq = format!(
            "[daq]\nnoise = {noise}\n[[daq.devices]]\nname = \"Dev1\"\ncoupling = \"dc\"\ninput_range = 20.0\n"
        );
        let run = write_case(
            &dir,
            include_str!("../configs/paper_case1_normal.toml"),
            1.0,
            &daq,
        );
        let out = dir.join(format!("{label}.mcap"));
        simulate(&run, &out, &[]);
        let rec = Recording::open(&out).unwrap();
        let channels: serde_json::Value =
            serde_json::from_str(&rec.metadata["daq"]["channels"]).unwrap();
        let ch = channels
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == "prox13x")
            .unwrap();
        let lsb_m = ch["lsb"].as_f64().unwrap() / ch["sensitivity"].as_f64().unwrap();
        let delay = ch["filter_delay"].as_f64().unwrap();
        // bound: half an LSB of quantization plus 0.1 LSB for the linear
        // interpolation and filter-phase residuals; with noise, 5 sigma of
        // the sensor and device noise at the ADC (about 0.6 mV rms)
        let noise_m = if noise {
            5.0 * 0.61e-3 / ch["sensitivity"].as_f64().unwrap()
        } else {
            0.0
        };
        let tol = 0.6 * lsb_m + noise_m;
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/interop/read_mcap.py");
        let o = Command::new(&py)
            .arg(script)
            .arg(&out)
            .args([
                "--expect",
                "/daq/Dev1/prox13x",
                "--expect",
                "/daq/Dev1/prox14y",
            ])
            .args(["--compare", "/daq/Dev1/prox13x=/truth/nodes:13.x"])
            .args(["--compare", "/daq/Dev1/prox13y=/truth/nodes:13.y"])
            .args(["--compare", "/daq/Dev1/prox14x=/truth/nodes:14.x"])
            .arg("--tolerance")
            .arg(tol.to_string())
            .arg("--delay")
            .arg(delay.to_string())
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        eprintln!("{label}: tolerance {tol:e} m (lsb {lsb_m:e} m), delay {delay:e} s\n{stdout}");
        assert!(
            o.status.success(),
            "python check failed: {stdout}{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

/// Same config and seed: bit-identical files; another seed: other noise.
#[test]
fn same_seed_same_bytes() {
    let dir = tmpdir("determinism");
    let run = write_run(&dir, 0.3, "");
    let (a, b, c) = (dir.join("a.mcap"), dir.join("b.mcap"), dir.join("c.mcap"));
    simulate(&run, &a, &[]);
    simulate(&run, &b, &[]);
    simulate(&run, &c, &["--seed", "7"]);
    let (a, b, c) = (
        std::fs::read(a).unwrap(),
        std::fs::read(b).unwrap(),
        std::fs::read(c).unwrap(),
    );
    assert_eq!(a, b, "same seed, different bytes");
    assert_ne!(a, c, "another seed, same bytes");
    // only the noise differs: the truth is the same
    let ra = Recording::open(&dir.join("a.mcap")).unwrap();
    let rc = Recording::open(&dir.join("c.mcap")).unwrap();
    let (na, nc) = (
        ra.truth_series("/truth/nodes").unwrap().unwrap(),
        rc.truth_series("/truth/nodes").unwrap().unwrap(),
    );
    assert!(na.len() > 100);
    assert_eq!(na, nc);
    let (wa, wc) = (
        ra.waveform("prox13x").unwrap(),
        rc.waveform("prox13x").unwrap(),
    );
    assert_ne!(wa.values, wc.values);
}

/// A recording process killed with SIGKILL leaves a readable file holding
/// everything up to about the last second before the kill.
#[test]
fn killed_recording_keeps_its_data() {
    let dir = tmpdir("kill");
    let run = write_run(&dir, 60.0, "");
    let out = dir.join("killed.mcap");
    let mut child = bin()
        .args(["simulate", "--progress-every", "0.2", "--config"])
        .arg(&run)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // read progress lines "t = X s of ..." until the run is past 3 s of output
    use std::io::BufRead;
    let stderr = child.stderr.take().unwrap();
    let mut reached = 0.0;
    let start = Instant::now();
    for line in std::io::BufReader::new(stderr).lines() {
        let line = line.unwrap();
        if let Some(t) = line
            .strip_prefix("progress: simulate t = ")
            .and_then(|r| r.split(' ').next())
        {
            reached = t.parse::<f64>().unwrap();
            if reached >= 3.0 {
                break;
            }
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
    }
    // SIGKILL: no destructor, no finish()
    child.kill().unwrap();
    let _ = child.wait();
    let rec = Recording::open(&out).unwrap();
    assert!(
        !rec.warnings.is_empty(),
        "a killed file must be reported as unfinished"
    );
    for w in &rec.waveforms {
        let end = w.t_start + w.duration();
        assert!(
            end >= reached - 1.2,
            "{}: data up to {end} s, the run had reached {reached} s",
            w.name
        );
    }
    let nodes = rec.truth_series("/truth/nodes").unwrap().unwrap();
    assert!(*nodes.time.last().unwrap() >= reached - 1.2);
    // the metadata and attachments written at the start survive
    assert!(rec.metadata.contains_key("rig") && rec.metadata.contains_key("run"));
    assert_eq!(rec.attachments.len(), 2);
}

/// A 16-bit channel costs at most 2.2 bytes per sample on disk, overhead
/// (truth off) included.
#[test]
fn sixteen_bit_channels_cost_at_most_2_2_bytes_per_sample() {
    let dir = tmpdir("size");
    let run = write_run(&dir, 3.0, "");
    let out = dir.join("size.mcap");
    simulate(&run, &out, &["--no-truth"]);
    let rec = Recording::open(&out).unwrap();
    let samples: u64 = rec.waveforms.iter().map(|w| w.samples).sum();
    assert!(rec.waveforms.iter().all(|w| w.format == "s16le"));
    let per = rec.bytes as f64 / samples as f64;
    eprintln!(
        "{} bytes for {samples} samples: {per:.3} bytes/sample",
        rec.bytes
    );
    assert!(per <= 2.2, "{per} bytes per sample");
}

/// Bad acquisition input fails before any simulation, naming the key.
#[test]
fn bad_daq_input_fails_before_simulating() {
    let dir = tmpdir("baddaq");
    let cases = [
        (
            "[[daq.sensors]]\nname = \"p\"\nkind = \"proximity\"\nnode = 99\n",
            "node 99",
        ),
        (
            "[[daq.devices]]\nname = \"Dev1\"\nsample_rate = 60000.0\n",
            "sample_rate",
        ),
        ("[[daq.devices]]\nname = \"Dev1\"\nbits = 40\n", "bits"),
        (
            "[[daq.devices]]\nname = \"Dev1\"\ninput_range = 0.0\n",
            "input_range",
        ),
        (
            "[[daq.sensors]]\nname = \"p\"\nkind = \"proximity\"\nnode = 13\n[[daq.sensors]]\nname = \"p\"\nkind = \"proximity\"\nnode = 14\n",
            "duplicate",
        ),
    ];
    for (daq, needle) in cases {
        let run = write_run(
            &dir,
            5.0,
            &format!("[daq]\n{}", daq.trim_start_matches("[daq]\n")),
        );
        let out = dir.join("bad.mcap");
        let _ = std::fs::remove_file(&out);
        let t = Instant::now();
        let o = bin()
            .args(["simulate", "--config"])
            .arg(&run)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "accepted: {daq}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains(needle), "`{needle}` not in: {err}");
        assert!(err.contains("run.toml"), "file not named: {err}");
        assert!(!out.exists(), "a file was created for a rejected config");
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "it simulated before failing"
        );
    }
}

/// The AVX2 kernels and the baseline ones give the same bytes, so files do
/// not depend on the machine's vector unit.
#[test]
fn simd_and_baseline_kernels_give_identical_files() {
    let dir = tmpdir("simd");
    let run = write_run(&dir, 0.3, "");
    let (a, b) = (dir.join("simd.mcap"), dir.join("baseline.mcap"));
    simulate(&run, &a, &[]);
    let o = bin()
        .env("ROTORDAQ_NO_SIMD", "1")
        .args(["simulate", "--config"])
        .arg(&run)
        .arg("--out")
        .arg(&b)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    // the modal method's kernels too
    let (a, b) = (dir.join("modal_simd.mcap"), dir.join("modal_baseline.mcap"));
    simulate(&run, &a, &["--method", "modal"]);
    let o = bin()
        .env("ROTORDAQ_NO_SIMD", "1")
        .args(["simulate", "--method", "modal", "--config"])
        .arg(&run)
        .arg("--out")
        .arg(&b)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
}

/// The acquisition and the recording on a thread of their own (the
/// default on 2 cores), or on one each (`--threads 3`, the default on 3 or
/// more), write the same bytes as on the solver's thread (`--threads 1`),
/// for both methods, with the Foxglove topics and the truth; a write
/// failure midway is reported the same way by all three.
#[test]
fn recording_thread_writes_the_same_bytes() {
    let dir = tmpdir("relay");
    let run = write_run(&dir, 0.3, "");
    for method in ["modal", "newmark"] {
        let files: Vec<Vec<u8>> = ["1", "2", "3"]
            .iter()
            .map(|threads| {
                let out = dir.join(format!("{method}_{threads}.mcap"));
                simulate(
                    &run,
                    &out,
                    &["--method", method, "--foxglove", "--threads", threads],
                );
                std::fs::read(out).unwrap()
            })
            .collect();
        assert!(
            files[0].len() > 100_000,
            "{method}: {} bytes",
            files[0].len()
        );
        assert!(
            files[1] == files[0],
            "{method}: the recording thread changed the file"
        );
        assert!(
            files[2] == files[0],
            "{method}: the acquisition thread changed the file"
        );
    }
    // a file size limit (RLIMIT_FSIZE, SIGXFSZ ignored: writes past it
    // fail with EFBIG) midway through the run: the write fails on the
    // recording thread, which stops the solver; both ways report it, keep
    // the same bytes and leave a file that reads back up to the cut
    let run = write_run(&dir, 4.0, "");
    let mut files = Vec::new();
    for threads in ["2", "1", "3"] {
        let out = dir.join(format!("cut{threads}.mcap"));
        let o = Command::new("sh")
            .arg("-c")
            .arg(format!(
                "trap '' XFSZ; ulimit -f 3000; exec \"$0\" -q simulate --threads {threads} --config \"$1\" --out \"$2\""
            ))
            .arg(env!("CARGO_BIN_EXE_rotordaq"))
            .arg(&run)
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "threads {threads}: {err}");
        assert!(
            err.contains("cut") && err.contains("os error 27") && err.contains("was kept"),
            "threads {threads}: {err}"
        );
        assert!(!err.contains("panicked"), "threads {threads}: {err}");
        let rec = Recording::open(&out).unwrap();
        assert!(!rec.warnings.is_empty(), "a cut file reads as unfinished");
        let w = rec.waveforms.iter().find(|w| w.name == "prox13x").unwrap();
        assert!(
            w.duration() > 0.2,
            "threads {threads}: {} s kept",
            w.duration()
        );
        files.push(std::fs::read(&out).unwrap());
    }
    assert!(files[0] == files[1], "the cut files differ (2, 1 threads)");
    assert!(files[2] == files[1], "the cut files differ (3, 1 threads)");
}

/// The CSV truth (`--out x.csv`) is the same bytes on one thread and on
/// two (the modal bases of the loose pedestal's other contact states then
/// built on a helper thread), and its rows follow the header.
#[test]
fn csv_truth_is_the_same_on_any_number_of_threads() {
    let dir = tmpdir("csv_threads");
    let run = write_run(&dir, 0.2, "");
    let files: Vec<String> = ["1", "2"]
        .iter()
        .map(|threads| {
            let out = dir.join(format!("truth{threads}.csv"));
            simulate(&run, &out, &["--method", "modal", "--threads", threads]);
            std::fs::read_to_string(out).unwrap()
        })
        .collect();
    assert!(files[0] == files[1], "the CSV truth depends on --threads");
    let mut lines = files[0].lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "time");
    let rows: Vec<&str> = lines.collect();
    // 0.2 s at the 1e-4 s output interval, both ends included
    assert_eq!(rows.len(), 2001);
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
}

/// `--foxglove` also writes `/truth/preview`: the truth's nodes and pedestal
/// decimated by 8 (1250 S/s from 10 kS/s) as one JSON object of numbers per
/// sample, which follows the truth blocks at the same times: the loose
/// case's node 13 and pedestal content lies mostly under the preview's
/// 562.5 Hz band, so the preview is the truth less what lies above it
/// (the same bound, 0.1 of the AC RMS, as the channels' previews in
/// `tests/foxglove_interop.rs`); its messages validate against the schema
/// the file embeds (with Python `jsonschema`, when available).
#[test]
fn foxglove_truth_preview_follows_the_truth() {
    let dir = tmpdir("truth_preview");
    let run = write_run(&dir, 1.0, "");
    let out = dir.join("fg.mcap");
    simulate(&run, &out, &["--foxglove"]);
    let rec = Recording::open(&out).unwrap();
    let nodes = rec.truth_series("/truth/nodes").unwrap().unwrap();
    let ped = rec.truth_series("/truth/pedestal").unwrap().unwrap();
    let preview = rec.json_messages("/truth/preview").unwrap();
    // 1 s at 1250 S/s, less the filter's tail
    assert!((1210..=1251).contains(&preview.len()), "{}", preview.len());
    let keys = [
        "inner_roller_pedestal_theta",
        "inner_roller_pedestal_zx",
        "inner_roller_pedestal_zy",
        "node13_x",
        "node13_y",
        "node14_x",
        "node14_y",
    ];
    for (key, series, signal) in [
        ("node13_x", &nodes, "13.x"),
        ("node13_y", &nodes, "13.y"),
        ("inner_roller_pedestal_zy", &ped, "inner_roller_pedestal.zy"),
    ] {
        let v = &series.signal(signal).unwrap().values;
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let ac = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
        let mut dd = 0.0;
        for (t, m) in &preview {
            let obj = m.as_object().unwrap();
            assert_eq!(obj.keys().map(String::as_str).collect::<Vec<_>>(), keys);
            let k = (t / nodes.dt).round() as usize;
            assert!(
                (t - series.time[k]).abs() < 1e-9,
                "{t} vs {}",
                series.time[k]
            );
            dd += (m[key].as_f64().unwrap() - v[k]).powi(2);
        }
        let rel = (dd / preview.len() as f64).sqrt() / ac;
        eprintln!("/truth/preview.{key}: RMS difference {rel:.4} of the truth's AC RMS {ac:.3e}");
        assert!(rel < 0.1, "{key}: {rel}");
    }
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let ch = summary
        .channels
        .values()
        .find(|c| c.topic == "/truth/preview")
        .unwrap();
    assert_eq!(
        (
            ch.metadata["decimation"].as_str(),
            ch.metadata["sample_rate_hz"].as_str()
        ),
        ("8", "1250")
    );
    if let Some(py) = python() {
        let script = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/interop/validate_json.py"
        );
        let o = Command::new(&py)
            .arg(script)
            .arg("--mcap")
            .arg(&out)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{text}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(text.contains("/truth/preview: "), "{text}");
    }
}
