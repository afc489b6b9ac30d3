//! A log written with `--foxglove` (preview topics, `/log`) read by
//! Foxglove's own open-source libraries (`tests/interop/node`: @mcap/core,
//! protobufjs on the file's FileDescriptorSet, @foxglove/schemas'
//! foxglove.Log), with the diagnosis sidecar of `analyze --foxglove-log`.
//! `.ci/run` installs them with `npm ci`; outside CI the test is skipped
//! with a notice when node or the packages are absent.

use rotordaq::config::{LoadedRun, Method};
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use std::path::Path;
use std::process::Command;

#[test]
fn foxglove_libraries_read_the_previews_and_the_log() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/node");
    let ready = dir.join("node_modules/@mcap/core").is_dir()
        && Command::new("node").arg("--version").output().is_ok();
    if !ready {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: node and tests/interop/node's packages must be installed (.ci/run does it)"
        );
        eprintln!("skipped: run `npm ci` in tests/interop/node (needs node) to enable this test");
        return;
    }
    let mut l = LoadedRun::embedded("paper_case1_loose.toml").unwrap();
    l.run.solver.duration = 1.0;
    l.run.solver.method = Method::Modal;
    l.revalidate().unwrap();
    let out = std::env::temp_dir().join(format!("rotordaq-foxglove-{}.mcap", std::process::id()));
    let opts = PipelineOptions {
        foxglove: true,
        ..PipelineOptions::default()
    };
    simulate_to_mcap(&l, &out, &opts).unwrap();
    let side = out.with_extension("diagnosis.mcap");
    let _ = std::fs::remove_file(&side);
    let a = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .arg("analyze")
        .arg(&out)
        .arg("--foxglove-log")
        .arg(&side)
        .output()
        .unwrap();
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let o = Command::new("node")
        .arg(dir.join("check_foxglove.mjs"))
        .arg(&out)
        .arg(&side)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&out);
    let _ = std::fs::remove_file(&side);
    let text = String::from_utf8_lossy(&o.stdout);
    eprintln!("{text}{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // 7 channels of 10240 samples, each 1/8 of it as preview, less the
    // filter's tail; start, one per-second impact summary, end
    assert!(
        text.contains("foxglove interop: 7 waveform channels"),
        "{text}"
    );
    let n: usize = text
        .split("channels, ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap();
    assert!((7 * 1240..=7 * 1280).contains(&n), "{n} preview samples");
    assert!(text.contains("3 log messages"), "{text}");
    // on the run's default timeline, 2026-01-01T00:00:00Z
    assert!(
        text.contains("from start_time_ns 1767225600000000000 (2026-01-01T00:00:00Z)"),
        "{text}"
    );
    // the sidecar: one message per finding (node 13, node 14, the pedestal),
    // the loose pedestal at WARNING (3) or ERROR (4), at the first sample
    // (within a block of the start)
    let d = text
        .lines()
        .find(|l| l.starts_with("foxglove diagnosis: "))
        .unwrap_or_else(|| panic!("{text}"));
    let n: usize = d["foxglove diagnosis: ".len()..]
        .split(' ')
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap();
    assert!(n >= 3, "{d}");
    assert!(
        d.contains("pedestal looseness at level 3") || d.contains("pedestal looseness at level 4"),
        "{d}"
    );
    let after: f64 = d
        .rsplit(", ")
        .next()
        .and_then(|v| v.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap();
    assert!((0.0..0.01).contains(&after), "{d}");
}

/// `--foxglove-log` naming the analysed log itself is refused before
/// anything is written.
#[test]
fn foxglove_log_refuses_the_input_as_output() {
    let log = Path::new(env!("CARGO_MANIFEST_DIR")).join("sample_logs/paper_case1_normal.mcap");
    let before = std::fs::read(&log).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .arg("analyze")
        .arg(&log)
        .arg("--foxglove-log")
        .arg(&log)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("--foxglove-log") && err.contains("refusing to overwrite"),
        "{err}"
    );
    assert_eq!(std::fs::read(&log).unwrap(), before);
}
