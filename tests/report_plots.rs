//! The HTML report's display units, spectrum range, overall trend and
//! shaft centreline (issue 16), against the analysis's own numbers and the
//! simulated ground truth.

use rotordaq::config::{LoadedRun, Method};
use rotordaq::daq::Coupling;
use rotordaq::pipeline::{PipelineOptions, simulate_to_mcap};
use rotordaq::recording::Recording;
use rotordaq::report::html::{HtmlOptions, SpectrumMax, render_html_with};
use rotordaq::report::trend::{centreline, levels, levels_from_samples};
use rotordaq::report::units::DisplayUnits;
use rotordaq::report::{AnalyzeOptions, analyze};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-plots-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// A short run of an embedded config (modal method), with a change to it.
fn run(config: &str, seconds: f64, name: &str, edit: impl FnOnce(&mut LoadedRun)) -> PathBuf {
    let mut l = LoadedRun::embedded(config).unwrap();
    l.run.solver.duration = seconds;
    l.run.solver.method = Method::Modal;
    edit(&mut l);
    l.revalidate().unwrap();
    let out = tmp(name);
    simulate_to_mcap(&l, &out, &PipelineOptions::default()).unwrap();
    out
}

/// The number in the table cell after the first cell whose text is `key`
/// in the part of `page` after `from`.
fn cell_after(page: &str, from: &str, key: &str) -> f64 {
    let rest = &page[page.find(from).unwrap()..];
    let cell = format!(">{key}</td>");
    // the peak table row: f, amplitude, labels; find the row by its label
    let at = rest.find(&cell).unwrap();
    let row_start = rest[..at].rfind("<tr>").unwrap();
    let row = &rest[row_start..at];
    let cells: Vec<&str> = row
        .split("<td class=\"n\">")
        .skip(1)
        .map(|c| c.split('<').next().unwrap())
        .collect();
    cells[1].trim().parse().unwrap()
}

/// The peak table states the analysis's 0-pk line amplitudes in the
/// chosen units: 2 A / 25.4 um mil pk-pk (imperial), 2 A / 1 um um pk-pk
/// (metric); the spectra reach the alias-free band fs / 2.56 by default,
/// the `--fmax` range when given.
#[test]
fn units_and_spectrum_range_of_the_page() {
    let out = run("paper_case1_loose.toml", 1.0, "units.mcap", |_| {});
    let rec = Recording::open(&out).unwrap();
    let report = analyze(&rec, &AnalyzeOptions::default()).unwrap();
    let c = report
        .channels
        .iter()
        .find(|c| c.name == "prox13x")
        .unwrap();
    let a = c
        .peaks
        .iter()
        .find(|p| p.label.as_deref() == Some("1X1"))
        .unwrap()
        .amplitude;
    let metric = render_html_with(&report, &rec, &HtmlOptions::default()).unwrap();
    let um = cell_after(&metric, "<h3>prox13x", "1X1");
    // 4 significant digits in the table
    assert!((um - 2.0 * a / 1e-6).abs() <= 1e-3 * um, "{um} vs {a}");
    assert!(metric.contains("amplitude (µm pk-pk)"));
    assert!(metric.contains("shown to 4000 Hz"), "fs / 2.56 = 4000 Hz");
    let imperial = HtmlOptions {
        units: DisplayUnits::parse("imperial").unwrap(),
        spectrum_max: SpectrumMax::parse("500hz").unwrap(),
    };
    let page = render_html_with(&report, &rec, &imperial).unwrap();
    let mil = cell_after(&page, "<h3>prox13x", "1X1");
    assert!(
        (mil - 2.0 * a / 25.4e-6).abs() <= 1e-3 * mil,
        "{mil} vs {a}"
    );
    assert!(page.contains("amplitude (mil pk-pk)"));
    assert!(page.contains("amplitude (g 0-pk)"), "accelerometer in g");
    assert!(page.contains("shown to 500 Hz"));
    // orders of the fastest shaft (90 Hz): 12X = 1080 Hz
    let twelve = HtmlOptions {
        spectrum_max: SpectrumMax::parse("12x").unwrap(),
        ..HtmlOptions::default()
    };
    let page = render_html_with(&report, &rec, &twelve).unwrap();
    assert!(page.contains("shown to 1080 Hz"));
    // no raw exponent on an axis: engineering factors or units instead
    assert!(
        !metric.contains("e-6</text>"),
        "an axis label in e-notation"
    );
}

/// The overall trend's levels read from the recorder's `/overall`
/// messages are the levels of the same 1024-sample blocks computed from
/// the samples; the page has the trend.
#[test]
fn overall_trend_matches_the_samples() {
    let out = run("paper_case1_loose.toml", 1.0, "trend.mcap", |_| {});
    let rec = Recording::open(&out).unwrap();
    for ch in ["prox13x", "acc_ped_y"] {
        let recorded = levels(&rec, ch).unwrap();
        let computed = levels_from_samples(&rec, ch, 1024).unwrap();
        assert_eq!(recorded.len(), 10, "{ch}: 1 s of 0.1 s blocks");
        assert_eq!(recorded.len(), computed.len());
        for (a, b) in recorded.iter().zip(&computed) {
            assert!((a.time - b.time).abs() < 1e-9, "{ch}: {a:?} {b:?}");
            let scale = a.rms.max(a.mean.abs());
            for (x, y) in [
                (a.mean, b.mean),
                (a.rms, b.rms),
                (a.peak_to_peak, b.peak_to_peak),
            ] {
                assert!((x - y).abs() <= 1e-6 * scale, "{ch}: {a:?} {b:?}");
            }
        }
    }
    let report = analyze(&rec, &AnalyzeOptions::default()).unwrap();
    let page = render_html_with(&report, &rec, &HtmlOptions::default()).unwrap();
    assert!(page.contains(">Overall trend</h2>"));
    assert!(page.contains("overall (µm pk-pk)") && page.contains("overall (m/s² 0-pk)"));
}

/// DC-coupled probes (24 V input range, as docs/acquisition.md says):
/// the centreline of node 13 is the shaft's mean position in the ground
/// truth (static sag under gravity included, -0.22 um at this node next
/// to a bearing) within 2 % plus 0.02 um (the ADC step is 0.047 um; the
/// noise dithers it and 10 240 samples average it); AC-coupled probes
/// give no centreline.
#[test]
fn centreline_of_dc_probes_is_the_mean_shaft_position() {
    let out = run("paper_case1_normal.toml", 1.0, "dc.mcap", |l| {
        for d in &mut l.run.daq.devices {
            d.coupling = Coupling::Dc;
            d.input_range = 24.0;
        }
    });
    let rec = Recording::open(&out).unwrap();
    let report = analyze(&rec, &AnalyzeOptions::default()).unwrap();
    let pair = report
        .orbits
        .iter()
        .find(|o| o.x_channel == "prox13x")
        .unwrap();
    let line = centreline(&rec, pair).unwrap();
    // 8 turns of the inner shaft (70 Hz): 0.114 s windows every 0.057 s
    assert_eq!(line.len(), 16);
    let mean = |k: usize| line.iter().map(|p| [p.1, p.2][k]).sum::<f64>() / line.len() as f64;
    let nodes = rec.truth_series("/truth/nodes").unwrap().unwrap();
    let truth = |axis: &str| {
        let v = &nodes.signal(&format!("13.{axis}")).unwrap().values;
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (tx, ty) = (truth("x"), truth("y"));
    // gravity pulls the shaft down: a real offset to find
    assert!(ty < -1e-7, "static sag {ty}");
    for (got, want) in [(mean(0), tx), (mean(1), ty)] {
        eprintln!("centreline {got:.4e} m, truth {want:.4e} m");
        assert!(
            (got - want).abs() <= 0.02 * want.abs() + 2e-8,
            "centreline {got} vs truth {want}"
        );
    }
    let page = render_html_with(&report, &rec, &HtmlOptions::default()).unwrap();
    assert!(page.contains(">Shaft centreline</h2>"));
    // the AC-coupled default has none
    let ac = run("paper_case1_normal.toml", 0.5, "ac.mcap", |_| {});
    let rec = Recording::open(&ac).unwrap();
    let report = analyze(&rec, &AnalyzeOptions::default()).unwrap();
    let page = render_html_with(&report, &rec, &HtmlOptions::default()).unwrap();
    assert!(!page.contains(">Shaft centreline</h2>"));
}

/// Through a run-up the 1X grows to several um while the (linear) rig's
/// shaft stays where gravity puts it: the DC probes' centreline must not
/// pick the vibration up. Its points stay within 0.05 um of each other,
/// where the recorder's plain 0.1 s block means (a fractional number of
/// turns each) scatter 4 times as much or more.
#[test]
fn centreline_ignores_the_vibration_through_a_run_up() {
    let mut l = LoadedRun::embedded("paper_case1_runup_normal.toml").unwrap();
    l.run.solver.duration = 3.0;
    for d in &mut l.run.daq.devices {
        d.coupling = Coupling::Dc;
        d.input_range = 24.0;
    }
    l.revalidate().unwrap();
    let out = tmp("dc_runup.mcap");
    let opts = PipelineOptions {
        truth: false,
        ..PipelineOptions::default()
    };
    simulate_to_mcap(&l, &out, &opts).unwrap();
    let rec = Recording::open(&out).unwrap();
    let report = analyze(&rec, &AnalyzeOptions::default()).unwrap();
    for pair in &report.orbits {
        let line = centreline(&rec, pair).unwrap();
        assert!(line.len() >= 10, "{}", line.len());
        let spread = |k: usize| {
            let v = line.iter().map(|p| [p.1, p.2][k]);
            v.clone().fold(f64::NEG_INFINITY, f64::max) - v.fold(f64::INFINITY, f64::min)
        };
        let pp = report
            .channels
            .iter()
            .find(|c| c.name == pair.x_channel)
            .unwrap()
            .waveform
            .peak_to_peak;
        eprintln!(
            "{}: centreline spread {:.4} / {:.4} um, waveform pk-pk {:.2} um",
            pair.location,
            1e6 * spread(0),
            1e6 * spread(1),
            1e6 * pp
        );
        assert!(pp > 2e-6, "a real vibration to ignore: {pp}");
        assert!(spread(0) < 5e-8 && spread(1) < 5e-8, "{}", pair.location);
        // the recorder's plain block means, for contrast
        let plain: Vec<f64> = levels(&rec, &pair.x_channel)
            .unwrap()
            .iter()
            .map(|l| l.mean)
            .collect();
        let ps = plain.iter().fold(f64::NEG_INFINITY, |m, v| m.max(*v))
            - plain.iter().fold(f64::INFINITY, |m, v| m.min(*v));
        eprintln!(
            "  plain block means of {}: spread {:.4} um",
            pair.x_channel,
            1e6 * ps
        );
        assert!(ps > 4.0 * spread(0), "{ps}");
    }
}
