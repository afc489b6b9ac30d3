//! A log written with `--foxglove` (preview topics, `/log`) read by
//! Foxglove's own open-source libraries (`tests/interop/node`: @mcap/core,
//! protobufjs on the file's FileDescriptorSet, @foxglove/schemas'
//! foxglove.Log). `.ci/run` installs them with `npm ci`; outside CI the test
//! is skipped with a notice when node or the packages are absent.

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
    let o = Command::new("node")
        .arg(dir.join("check_foxglove.mjs"))
        .arg(&out)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&out);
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
}
