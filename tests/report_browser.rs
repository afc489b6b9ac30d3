//! The HTML reports render in a real browser: headless Chromium (Debian's
//! `chromium`) screenshots the report of a sample log through
//! `scripts/render_report.sh`, builds the run-up and Campbell pages' DOM,
//! and runs the interactive page (`analyze --html OUT --interactive`) with
//! every host name unresolvable, so that it has to work offline: the DOM
//! it builds holds the plots and the cursor readouts placed through the
//! URL hash and the mouse. `.ci/run` installs chromium; outside CI the
//! tests are skipped with a message when it is absent.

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

/// The DOM headless Chromium builds for `url`, without network.
fn dom(profile: &Path, url: &str) -> String {
    let o = Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--host-resolver-rules=MAP * ~NOTFOUND",
            "--virtual-time-budget=5000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(url)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// The value of attribute `name` in the tag text `tag`.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let k = format!(" {name}=\"");
    let i = tag.find(&k)? + k.len();
    Some(&tag[i..i + tag[i..].find('"')?])
}

/// Readout rows of channel `i`'s table: (k, marker Hz text, line Hz, amplitude).
fn readout(d: &str, i: usize) -> Vec<(i64, String, f64, f64)> {
    let start = d
        .find(&format!("id=\"ro-{i}\""))
        .unwrap_or_else(|| panic!("no readout {i}"));
    let end = start + d[start..].find("</table>").unwrap_or(0);
    d[start..end]
        .split("<tr ")
        .skip(1)
        .map(|r| {
            let tag = &format!(" {}", &r[..r.find('>').unwrap()]);
            let num = |n: &str| attr(tag, n).map_or(f64::NAN, |v| v.parse().unwrap());
            (
                attr(tag, "data-k").unwrap().parse().unwrap(),
                attr(tag, "data-f").unwrap().to_string(),
                num("data-line-f"),
                num("data-a"),
            )
        })
        .collect()
}

#[test]
fn interactive_page_runs_offline_in_headless_chromium() {
    if !chromium_present() {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("rotordaq_interactive_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (page, json) = (dir.join("i.html"), dir.join("r.json"));
    let o = Command::new(env!("CARGO_BIN_EXE_rotordaq"))
        .arg("analyze")
        .arg(root.join("sample_logs/paper_case1_loose.mcap"))
        .arg("--json")
        .arg(&json)
        .arg("--html")
        .arg(&page)
        .arg("--interactive")
        .args(["--units", "si"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let chans = report["channels"].as_array().unwrap();
    let hz = report["speeds"]["shafts"][0]["hz"].as_f64().unwrap();
    let hz2 = report["speeds"]["shafts"][1]["hz"].as_f64().unwrap();
    let profile = dir.join("profile");
    let url = format!("file://{}", page.display());

    // Harmonic cursor at the first shaft's 1X, from the URL hash.
    let d = dom(&profile, &format!("{url}#harmonic={hz}"));
    let status = &d[d.find("<div id=\"status\"").expect("no status")..];
    let status = &status[..status.find('>').unwrap()];
    assert_eq!(attr(status, "data-error"), None, "script error: {status}");
    assert_eq!(attr(status, "data-ready"), Some("1"), "{status}");
    // waveform and spectrum per channel, one canvas each
    let plots = 2 * chans.len();
    assert_eq!(attr(status, "data-plots"), Some(plots.to_string().as_str()));
    assert_eq!(d.matches("<canvas").count(), plots);
    assert_eq!(d.matches("class=\"uplot").count(), plots);
    for (i, c) in chans.iter().enumerate() {
        let rows = readout(&d, i);
        let df = c["spectrum"]["resolution_hz"].as_f64().unwrap();
        // every harmonic of 1X up to the plotted range, in order
        assert!(rows.len() >= 10, "{}: {} rows", c["name"], rows.len());
        for (j, (k, f, line, _)) in rows.iter().enumerate() {
            assert_eq!(*k, j as i64 + 1);
            assert_eq!(f, &format!("{:.3}", *k as f64 * hz));
            assert!((line - *k as f64 * hz).abs() <= df * 1.000001, "{line}");
        }
        // the 2X readout: the report's 2X1 amplitude, read off the bins
        // (at most Hann's 1.42 dB scalloping below its refined value)
        let a2 = c["orders"]
            .as_array()
            .unwrap()
            .iter()
            .find(|o| o["label"] == "2X1")
            .unwrap()["amplitude"]
            .as_f64()
            .unwrap();
        let r = rows[1].3;
        assert!(r <= a2 * (1.0 + 1e-5) && r >= 0.849 * a2, "{r} vs {a2}");
        // and its orders of both shafts
        let row = &d[d.find(&format!("id=\"ro-{i}\"")).unwrap()..];
        let row = &row[row.find("data-k=\"2\"").unwrap()..];
        let row = &row[..row.find("</tr>").unwrap()];
        let want = format!("2.000 X1 (inner), {:.3} X2 (outer)", 2.0 * hz / hz2);
        assert!(row.contains(&want), "{row}");
    }

    // Sideband cursor around 2X at +-1X, k <= 2, on the spectra zoomed to
    // 0..(4.5 x 1X): the harmonic cursor would list 4 lines there.
    let d = dom(
        &profile,
        &format!("{url}#sideband={},{hz},2&x=0,{}", 2.0 * hz, 4.5 * hz),
    );
    for i in 0..chans.len() {
        let rows = readout(&d, i);
        let ks: Vec<i64> = rows.iter().map(|r| r.0).collect();
        assert_eq!(ks, vec![-1, 0, 1, 2], "f_c - 2 df = 0 Hz is left out");
        for (k, f, _, a) in &rows {
            assert_eq!(f, &format!("{:.3}", (2 + k) as f64 * hz));
            assert!(*a > 0.0);
        }
    }
    let d = dom(&profile, &format!("{url}#harmonic={hz}&x=0,{}", 4.5 * hz));
    assert_eq!(readout(&d, 0).len(), 4, "harmonics up to the zoomed range");

    // The mouse, through the DevTools protocol (Node's own modules; node
    // is in CI for tests/foxglove_interop.rs).
    if Command::new("node").arg("--version").output().is_ok() {
        let df = chans[0]["spectrum"]["resolution_hz"].as_f64().unwrap();
        mouse_steps(root, &page, &dir.join("profile-mouse"), hz, df, plots);
    } else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: node must be installed"
        );
        eprintln!("skipped the mouse steps: node not installed");
    }

    // The look of it: a screenshot that is not blank.
    let png = dir.join("i.png");
    let o = Command::new("sh")
        .arg(root.join("scripts/render_report.sh"))
        .arg(&page)
        .arg(&png)
        .arg("1400,3000")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert!(
        bytes.len() > 100_000,
        "screenshot only {} bytes",
        bytes.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Drag-zoom, shift+drag pan, double-click reset and cursor clicks on the
/// first spectrum (`tests/browser/interactive_mouse.mjs`); `hz` is the
/// first shaft's 1X, `df` the first channel's bin spacing, `plots` the
/// page's number of plots. Clicks snap to the line they were aimed at.
fn mouse_steps(root: &Path, page: &Path, profile: &Path, hz: f64, df: f64, plots: usize) {
    let o = Command::new("node")
        .arg(root.join("tests/browser/interactive_mouse.mjs"))
        .arg(page)
        .arg(profile)
        .arg(hz.to_string())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)));
    let list = |k: &str| -> Vec<f64> {
        v[k].as_array()
            .unwrap_or_else(|| panic!("no {k}: {v}"))
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let fmax = v["fmax"].as_f64().unwrap();
    let harmonics = |top: f64| -> Vec<f64> {
        (1..=(top / hz).floor() as usize)
            .map(|k| (k as f64 * hz * 1e3).round() / 1e3)
            .collect()
    };
    assert_eq!(list("initial"), harmonics(fmax));
    // zoomed to H/14 .. 5.7 H: 1X..5X; panned right by a quarter of that
    // span, to 7.1 H: 1X..7X; reset: the full range again
    assert_eq!(list("zoomed"), harmonics(5.7 * hz));
    assert_eq!(
        list("panned"),
        harmonics((5.7 + 0.25 * (5.7 - 1.0 / 14.0)) * hz)
    );
    assert_eq!(list("reset"), harmonics(fmax));
    // a click aimed at 3X snaps to the 3X line (its bin: within half a bin
    // of 3X, as the cursor's harmonics then are of theirs)
    let c = list("clickedRows");
    assert!((c[0] - 3.0 * hz).abs() <= 0.5 * df, "click at 3X: {c:?}");
    assert!((c[1] / c[0] - 2.0).abs() < 1e-4, "{c:?}");
    // sideband: centre on the 2X line, spacing 1X; rows from f_c - df to
    // f_c + 3 df (f_c - 2 df, about 0 Hz, is listed only when above it)
    let mut s = list("sidebandRows");
    s.retain(|f| *f > 0.5 * hz);
    assert_eq!(s.len(), 5, "{s:?}");
    assert!((s[1] - 2.0 * hz).abs() <= 0.5 * df, "{s:?}");
    assert!(((s[2] - s[1]) - hz).abs() <= df, "{s:?}");
    // log amplitude: the spectra drawn again, the cursor kept
    assert!(v["error"].is_null(), "{v}");
    assert_eq!(v["logCanvases"].as_u64(), Some(plots as u64));
    assert_eq!(list("logSidebandRows"), list("sidebandRows"));
}
