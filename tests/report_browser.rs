//! The HTML report renders in a real browser: headless Chromium (Debian's
//! `chromium`) screenshots the report of a sample log through
//! `scripts/render_report.sh`. `.ci/run` installs chromium; outside CI the
//! test is skipped with a message when chromium is absent.

use std::path::Path;
use std::process::Command;

/// Whether chromium runs; outside CI its absence skips the test with a
/// message, under CI it fails.
fn chromium_present() -> bool {
    if Command::new("chromium").arg("--version").output().is_ok() {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "CI: chromium must be installed (.ci/run does it)"
    );
    eprintln!("skipped: chromium not installed (apt-get install -y chromium)");
    false
}

#[test]
fn report_renders_in_headless_chromium() {
    if !chromium_present() {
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

/// The run-up pages in the browser: headless Chromium loads the HTML report
/// of a short run-up of the bolted rig and `campbell --html`; the DOM it
/// builds holds the Bode and polar plots of every probe and shaft, the APHT
/// tables, the rpm and full-spectrum cascades, the waterfalls with their
/// colour bars, the overall trend, the keyphasor marks and the Campbell
/// diagram with its critical speeds, and the screenshots are not blank.
#[test]
fn runup_and_campbell_pages_render_in_headless_chromium() {
    if !chromium_present() {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("rotordaq_browser_ru_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bin = env!("CARGO_BIN_EXE_rotordaq");
    let config = root.join("configs/paper_case1_runup_normal.toml");
    let (log, html, camp) = (dir.join("ru.mcap"), dir.join("ru.html"), dir.join("c.html"));
    // 4 s of the ramp: inner 1900 -> 2340 rpm, a 23 % span
    let o = Command::new(bin)
        .args(["simulate", "--no-truth", "--duration", "4", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&log)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(bin)
        .arg("analyze")
        .arg(&log)
        .arg("--html")
        .arg(&html)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(bin)
        .args([
            "campbell", "--from", "1500", "--to", "3500", "--steps", "21", "--config",
        ])
        .arg(&config)
        .arg("--html")
        .arg(&camp)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dom = |page: &Path| -> String {
        let profile = dir.join("profile");
        let o = Command::new("chromium")
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg("--dump-dom")
            .arg(format!("file://{}", page.display()))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    let d = dom(&html);
    assert!(d.contains(">Bode and polar plots</h2>"), "no Bode section");
    // 4 probes and the accelerometer, against each of the 2 shafts
    assert_eq!(d.matches("<title>Bode plot of").count(), 10);
    assert_eq!(d.matches("<title>Polar plot of").count(), 10);
    assert_eq!(d.matches("<summary>APHT table of").count(), 10);
    assert!(
        d.contains("<nav>") && d.contains("href=\"#s1\""),
        "no contents"
    );
    // cascades: the 4 analysed probes' rpm cascades (MAX_PLOTS) and the 2
    // probe pairs' full-spectrum ones, drawn rows (paths) and order lines
    assert!(d.contains(">Cascades</h2>"), "no cascades");
    assert_eq!(d.matches("rpm cascade</title>").count(), 4);
    assert_eq!(d.matches("full-spectrum cascade</title>").count(), 2);
    assert!(d.matches("class=\"casc\"").count() >= 6 * 8, "cascade rows");
    // 1900 -> 2340 rpm inner: the outer shaft's 1X crosses its critical
    // (2620 rpm outer = 2038 rpm inner), the inner's (2658 rpm) is not reached
    assert!(d.contains("1X2 peaks at 26"), "no cascade peak of 1X2");
    assert!(d.contains("1X1: no peak inside the sweep"));
    // waterfalls with a heading and a colour bar each
    let falls = d.matches("waterfall</h3>").count();
    assert!(falls >= 1 && d.matches(">dB re</text>").count() == falls);
    // the overall trend and the keyphasor marks
    assert!(d.contains(">Overall trend</h2>") && d.contains("<title>overall trend"));
    assert!(d.matches("class=\"kpm\"").count() >= 20, "keyphasor marks");
    let c = dom(&camp);
    assert_eq!(c.matches("<svg").count(), 1);
    assert!(c.contains("<td>1X inner</td>") && c.contains("<td>1X outer</td>"));
    for (page, size) in [(&html, "1400,6000"), (&camp, "900,900")] {
        let png = page.with_extension("png");
        let o = Command::new("sh")
            .arg(root.join("scripts/render_report.sh"))
            .arg(page)
            .arg(&png)
            .arg(size)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
        // a blank page of that size compresses to a few kB
        assert!(
            bytes.len() > 40_000,
            "{}: {} bytes",
            png.display(),
            bytes.len()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
