//! The HTML report renders in a real browser: headless Chromium (Debian's
//! `chromium`) screenshots the report of a sample log through
//! `scripts/render_report.sh`. `.ci/run` installs chromium; outside CI the
//! test is skipped with a message when chromium is absent.

use std::path::Path;
use std::process::Command;

#[test]
fn report_renders_in_headless_chromium() {
    if Command::new("chromium").arg("--version").output().is_err() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: chromium must be installed (.ci/run does it)"
        );
        eprintln!("skipped: chromium not installed (apt-get install -y chromium)");
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("rotordaq_browser_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (html, png) = (dir.join("r.html"), dir.join("r.png"));
    let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .arg("analyze")
        .arg(root.join("sample_logs/paper_case1_loose.mcap"))
        .arg("--html")
        .arg(&html)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new("sh")
        .arg(root.join("scripts/render_report.sh"))
        .arg(&html)
        .arg(&png)
        .arg("1400,4000")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    // IHDR: width and height as asked.
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!((w, h), (1400, 4000));
    // A blank 1400 x 4000 page compresses to a few kB; text and plots
    // make it far larger.
    assert!(
        bytes.len() > 100_000,
        "screenshot only {} bytes",
        bytes.len()
    );
}
