//! `rotordaq dataset baseline`: single-feature thresholds and the logistic
//! regression on small feature tables made here, with values worked out by
//! hand, and its errors.

use rotordaq::dataset::baseline::{self, Logistic, Options, fit_stump, read_table};
use rotordaq::dataset::table::{Column, Values, write_parquet};
use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_rotordaq");

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-baseline-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// (split, label, sep, mixed): `sep` splits a | b at 5 on train, `mixed`
/// interleaves them (a: 1 3 5 7, b: 2 4 6 8).
const ROWS: [(&str, &str, f64, f64); 14] = [
    ("train", "a", 1.0, 1.0),
    ("train", "a", 2.0, 3.0),
    ("train", "a", 3.0, 5.0),
    ("train", "a", 4.0, 7.0),
    ("train", "b", 6.0, 2.0),
    ("train", "b", 7.0, 4.0),
    ("train", "b", 8.0, 6.0),
    ("train", "b", 9.0, 8.0),
    ("validation", "a", 3.5, 5.2),
    ("validation", "b", 6.5, 5.8),
    ("test", "a", 0.0, 5.0),
    ("test", "a", 4.5, 6.0),
    ("test", "b", 5.5, 9.0),
    ("test", "b", 10.0, 2.0),
];

/// A dataset directory with `features.csv` in the layout `dataset
/// --features` writes (ids, split, label, configured state, features,
/// the analyzer's verdicts).
fn csv_dataset(name: &str, rows: &[(&str, &str, f64, f64)]) -> PathBuf {
    let d = tmpdir(name);
    std::fs::write(d.join("sweep.json"), "{}\n").unwrap();
    let mut s = String::from(
        "run_id,split,label,configured_state,sep,mixed,analyzer_loose,analyzer_faults\n",
    );
    for (i, (sp, l, a, b)) in rows.iter().enumerate() {
        s.push_str(&format!("r{i:02},{sp},{l},{l},{a},{b},{},\n", i % 2));
    }
    std::fs::write(d.join("features.csv"), s).unwrap();
    d
}

#[test]
fn stumps_match_the_hand_computed_thresholds() {
    let d = csv_dataset("stumps", &ROWS);
    let t = read_table(&d).unwrap();
    let r = baseline::baseline(&t, &Options::default()).unwrap();
    assert_eq!(r.classes, ["a", "b"]);
    // the analyzer's verdicts, the ids and labels are no features
    assert_eq!(r.features, ["sep", "mixed"]);
    assert_eq!(r.balance["train"], [4, 4]);
    assert_eq!(r.balance["validation"], [1, 1]);
    assert_eq!(r.balance["test"], [2, 2]);
    let sep = &r.single_feature[0];
    assert_eq!(sep.feature, "sep");
    // midway between 4 (last a) and 6 (first b)
    assert_eq!(sep.threshold, 5.0);
    assert_eq!((sep.below.as_str(), sep.above.as_str()), ("a", "b"));
    assert_eq!(sep.train_accuracy, 1.0);
    assert_eq!(sep.validation_accuracy, Some(1.0));
    assert_eq!(sep.test_accuracy, 1.0);
    let mixed = &r.single_feature[1];
    assert_eq!(mixed.feature, "mixed");
    // Every cut of 1a 2b 3a 4b 5a 6b 7a 8b, rows right below + above (the
    // majority of each side, ties to a): 1.5: 1 + 4 = 5, 2.5: 1 + 3 = 4,
    // 3.5: 2 + 3 = 5, 4.5: 2 + 2 = 4, 5.5: 3 + 2 = 5, 6.5: 3 + 1 = 4,
    // 7.5: 4 + 1 = 5. Best 5 of 8, first at 1.5: a below, b above.
    assert_eq!(mixed.threshold, 1.5);
    assert_eq!((mixed.below.as_str(), mixed.above.as_str()), ("a", "b"));
    assert_eq!(mixed.train_accuracy, 5.0 / 8.0);
    // test: 5 (b, wrong), 6 (b, wrong), 9 (b, right), 2 (b, right)
    assert_eq!(mixed.test_accuracy, 0.5);
    // validation: 5.2 -> b (wrong), 5.8 -> b (right)
    assert_eq!(mixed.validation_accuracy, Some(0.5));
    // the same stump from the function itself
    let x: Vec<f64> = ROWS[..8].iter().map(|r| r.3).collect();
    let y = [0, 0, 0, 0, 1, 1, 1, 1];
    assert_eq!(fit_stump(&x, &y, 2), Some((1.5, 0, 1, 5)));
    // a missing value sits below every threshold
    let x = [f64::NAN, f64::NAN, 1.0, 2.0];
    assert_eq!(
        fit_stump(&x, &[0, 0, 1, 1], 2),
        Some((f64::NEG_INFINITY, 0, 1, 4))
    );
    // one distinct value: no stump
    assert_eq!(fit_stump(&[3.0, 3.0], &[0, 1], 2), None);
    // the logistic regression: every test row is counted once
    let c = &r.logistic_test.confusion;
    assert_eq!(c.iter().flatten().sum::<usize>(), 4);
    assert_eq!(r.logistic_test.rows, 4);
}

#[test]
fn two_thresholds_separate_three_ordered_classes_that_one_cannot() {
    // `sep` orders a < b < c (train a: 1 2, b: 4 5, c: 7 8); `mixed`
    // interleaves them (a: 1 4, b: 2 5, c: 3 6)
    let rows = [
        ("train", "a", 1.0, 1.0),
        ("train", "a", 2.0, 4.0),
        ("train", "b", 4.0, 2.0),
        ("train", "b", 5.0, 5.0),
        ("train", "c", 7.0, 3.0),
        ("train", "c", 8.0, 6.0),
        ("validation", "b", 4.5, 1.5),
        ("test", "a", 0.0, 9.0),
        ("test", "b", 4.5, 9.0),
        ("test", "c", 9.0, 9.0),
    ];
    let d = csv_dataset("intervals", &rows);
    let r = baseline::baseline(&read_table(&d).unwrap(), &Options::default()).unwrap();
    let iv = &r.two_thresholds[0];
    assert_eq!(iv.feature, "sep");
    // midway between 2 and 4, and between 5 and 7
    assert_eq!((iv.low, iv.high), (3.0, 6.0));
    assert_eq!(iv.classes, ["a", "b", "c"]);
    assert_eq!(iv.train_accuracy, 1.0);
    assert_eq!(iv.validation_accuracy, Some(1.0));
    assert_eq!(iv.test_accuracy, 1.0);
    // one threshold names two of the three classes: 4 of 6 on train
    let st = r
        .single_feature
        .iter()
        .find(|s| s.feature == "sep")
        .unwrap();
    assert_eq!(st.train_accuracy, 4.0 / 6.0);
    // `mixed`, sorted 1a 2b 3c 4a 5b 6c, rows right of each pair of cuts
    // (each segment's majority, ties to the first class): 4 for the cuts
    // after rows 1|2, 1|5 and 4|5 ([1a] [2b] [3c 4a 5b 6c]: 1 + 1 + 2 with
    // c the majority of 3c 4a 5b 6c), 3 for every other pair; the first
    // best is the lowest pair, 1.5 and 2.5
    let mx = r
        .two_thresholds
        .iter()
        .find(|s| s.feature == "mixed")
        .unwrap();
    assert_eq!((mx.low, mx.high), (1.5, 2.5));
    assert_eq!(mx.classes, ["a", "b", "c"]);
    assert_eq!(mx.train_accuracy, 4.0 / 6.0);
    // the text report lists the rule
    let text = baseline::render(&r, 5);
    assert!(
        text.contains("two thresholds")
            && text.contains("a if <= 3.0000e0, b if <= 6.0000e0, else c"),
        "{text}"
    );
}

#[test]
fn parquet_and_csv_tables_give_the_same_result() {
    let d = csv_dataset("parquet", &ROWS);
    let from_csv = baseline::baseline(&read_table(&d).unwrap(), &Options::default()).unwrap();
    let s = |f: fn(&(&str, &str, f64, f64)) -> String| {
        Values::Str(ROWS.iter().map(|r| Some(f(r))).collect())
    };
    let cols = vec![
        Column::new(
            "run_id",
            "",
            Values::Str((0..ROWS.len()).map(|i| Some(format!("r{i:02}"))).collect()),
        ),
        Column::new("split", "", s(|r| r.0.to_string())),
        Column::new("label", "", s(|r| r.1.to_string())),
        Column::new("configured_state", "", s(|r| r.1.to_string())),
        Column::new(
            "sep",
            "m",
            Values::F64(ROWS.iter().map(|r| Some(r.2)).collect()),
        ),
        Column::new(
            "mix.1/2X",
            "1",
            Values::F64(ROWS.iter().map(|r| Some(r.3)).collect()),
        ),
        Column::new(
            "analyzer_loose",
            "",
            Values::Bool(ROWS.iter().map(|_| Some(true)).collect()),
        ),
    ];
    write_parquet(&d.join("features.parquet"), &cols, "run_id").unwrap();
    let t = read_table(&d).unwrap();
    assert!(t.path.ends_with("features.parquet"));
    let from_pq = baseline::baseline(&t, &Options::default()).unwrap();
    // the Parquet names map back to the CSV's (`mix.1/2X`, not `mix__1_over_2X`)
    assert_eq!(from_pq.features, ["sep", "mix.1/2X"]);
    assert_eq!(from_pq.single_feature[1].threshold, 1.5);
    assert_eq!(from_pq.single_feature, {
        let mut v = from_csv.single_feature.clone();
        v[1].feature = "mix.1/2X".into();
        v
    });
    assert_eq!(from_pq.logistic_test, from_csv.logistic_test);
    // --features by either name
    let o = Options {
        label: "configured_state".into(),
        features: vec!["mix__1_over_2X".into()],
        classes: Vec::new(),
    };
    let one = baseline::baseline(&t, &o).unwrap();
    assert_eq!(one.features, ["mix.1/2X"]);
    assert_eq!(one.label, "configured_state");
}

#[test]
fn logistic_regression_gets_a_linearly_separable_case_right() {
    // u + v > 0 is class 1; neither u nor v alone separates the classes.
    // The grid is symmetric, so the fitted boundary is u + v = 0.
    let mut x = Vec::new();
    let mut y = Vec::new();
    for u in -4i32..=4 {
        for v in -4..=4 {
            if (u + v).abs() >= 2 {
                x.push(vec![f64::from(u), f64::from(v)]);
                y.push(usize::from(u + v > 0));
            }
        }
    }
    let lr = Logistic::fit(&x, &y).unwrap();
    let test = vec![
        vec![-2.5, 0.5],
        vec![0.5, -2.5],
        vec![3.0, -4.0],
        vec![2.5, -0.5],
        vec![-0.5, 2.5],
        vec![-3.0, 4.5],
    ];
    let truth = [0, 0, 0, 1, 1, 1];
    let pred = lr.predict(&test).unwrap();
    assert_eq!(pred, truth);
    let s = baseline::scores(&truth, &pred, 2);
    assert_eq!(s.confusion, [[3, 0], [0, 3]]);
    assert_eq!(s.accuracy, 1.0);
    assert_eq!(s.balanced_accuracy, 1.0);
    // the best single threshold on u alone cannot do it
    let u: Vec<f64> = x.iter().map(|r| r[0]).collect();
    let (_, _, _, right) = fit_stump(&u, &y, 2).unwrap();
    assert!(right < y.len(), "{right} of {}", y.len());
    // scores by hand: 3 classes, one never predicted, one absent
    let s = baseline::scores(&[0, 0, 1, 1], &[0, 1, 1, 1], 3);
    assert_eq!(s.confusion, [[1, 1, 0], [0, 2, 0], [0, 0, 0]]);
    assert_eq!(s.accuracy, 0.75);
    assert_eq!(s.recall, [Some(0.5), Some(1.0), None]);
    assert_eq!(s.precision, [Some(1.0), Some(2.0 / 3.0), None]);
    assert_eq!(s.balanced_accuracy, 0.75);
}

fn run(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(BIN).args(args).output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn p(d: &Path) -> &str {
    d.to_str().unwrap()
}

#[test]
fn command_reports_and_refuses_bad_input() {
    let d = csv_dataset("cli", &ROWS);
    let (ok, out, err) = run(&["dataset", "baseline", p(&d)]);
    assert!(ok, "{err}");
    assert!(out.contains("sep"), "{out}");
    assert!(out.contains("rows: true, columns: predicted"), "{out}");
    let (ok, out, err) = run(&["dataset", "baseline", p(&d), "--json"]);
    assert!(ok, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["command"], "dataset baseline");
    assert_eq!(j["single_feature"][0]["threshold"], 5.0);
    assert_eq!(j["classes"], serde_json::json!(["a", "b"]));
    let n: u64 = j["logistic_test"]["confusion"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap())
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(n, 4);

    let fail = |args: &[&str], want: &[&str]| {
        let (ok, _, err) = run(args);
        assert!(!ok, "{args:?} succeeded");
        for w in want {
            assert!(err.contains(w), "{args:?}: {err}");
        }
        assert!(!err.contains("panicked"), "{err}");
    };
    // no dataset
    let none = tmpdir("none");
    fail(
        &["dataset", "baseline", p(&none)],
        &[p(&none), "not a dataset directory"],
    );
    fail(
        &["dataset", "baseline", p(&none.join("missing"))],
        &["missing", "not a directory"],
    );
    // a dataset without features
    std::fs::write(none.join("sweep.json"), "{}\n").unwrap();
    fail(
        &["dataset", "baseline", p(&none)],
        &["no feature table", "--features"],
    );
    // a label key that is not there
    fail(
        &["dataset", "baseline", p(&d), "--label", "nope"],
        &["features.csv", "no column `nope`"],
    );
    fail(
        &["dataset", "baseline", p(&d), "--features", "sep,nah"],
        &["features.csv", "no column `nah`"],
    );
    fail(
        &["dataset", "baseline", p(&d), "--classes", "a,zz"],
        &["features.csv", "no row has `label` = `zz`"],
    );
    // --classes keeps the rows of those classes only
    let (ok, out, err) = run(&["dataset", "baseline", p(&d), "--classes", "b", "--json"]);
    assert!(!ok, "{out}");
    assert!(err.contains("has one class (`b`)"), "{err}");
    // one class on train
    let one: Vec<_> = ROWS.iter().map(|r| (r.0, "a", r.2, r.3)).collect();
    let d1 = csv_dataset("oneclass", &one);
    fail(
        &["dataset", "baseline", p(&d1)],
        &["features.csv", "label `label` has one class (`a`)"],
    );
    // an empty test split
    let no_test: Vec<_> = ROWS.iter().copied().filter(|r| r.0 != "test").collect();
    let d2 = csv_dataset("notest", &no_test);
    fail(
        &["dataset", "baseline", p(&d2)],
        &["features.csv", "the test split has no rows"],
    );
}

/// A small version of the shipped `benchmark_nuisance` sweep (3 runs per
/// grid point, 0.05 s run-in + 0.1 s output): every run is Newmark, the
/// parameters of a fault a run does not have are not drawn, the labels
/// follow the ground truth (`rub` only where the rotor touched, `loose_*`
/// only for a loosened pedestal), and the baseline runs on the result. The
/// benchmark's figures themselves need the full sweep (docs/datasets.md,
/// "Benchmark", for the commands).
#[test]
fn benchmark_sweep_labels_follow_the_truth() {
    use rotordaq::config::Method;
    use rotordaq::dataset::{DatasetOptions, Sweep, run_sweep};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/sweeps/benchmark_nuisance.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let small = text
        .replace("samples = 75 ", "samples = 3 ")
        .replace(
            "\"run.solver.duration\" = 0.4",
            "\"run.solver.duration\" = 0.1",
        )
        .replace(
            "\"run.solver.run_in\" = 0.2",
            "\"run.solver.run_in\" = 0.05",
        );
    assert_ne!(small, text);
    let sweep = Sweep::from_text(&path, &small).unwrap();
    let plan = sweep.plan().unwrap();
    assert_eq!(plan.len(), 12);
    let rub_axes = [
        "rub_clearance_m",
        "rub_contact_stiffness",
        "rub_friction",
        "rub_offset_x_m",
        "rub_offset_y_m",
    ];
    for p in &plan {
        let l = sweep.load_run(p).unwrap();
        assert_eq!(l.run.method(), Method::Newmark);
        let rub_on = l.run.active_rub().is_some();
        assert_eq!(p.configured.rub.is_empty(), !rub_on);
        for a in rub_axes {
            assert_eq!(p.inactive.iter().any(|n| n == a), !rub_on, "{a}");
        }
        let loose = p.configured.state == "loose";
        assert_eq!(p.inactive.iter().any(|n| n == "gap_m"), !loose);
    }
    let d = tmpdir("bench-small");
    let opts = DatasetOptions {
        jobs: 2,
        features: true,
        ..DatasetOptions::default()
    };
    run_sweep(&sweep, &d, &opts).unwrap();
    let (rows, bad) = rotordaq::dataset::manifest::read_jsonl(&d.join("manifest.jsonl")).unwrap();
    assert_eq!((rows.len(), bad), (12, 0));
    for r in &rows {
        if r.status != "ok" {
            // heavy rub with friction: dry whip, which the rig's damping
            // does not hold (docs/datasets.md, "Benchmark")
            assert!(
                !r.rub.is_empty() && r.error.contains("diverged"),
                "{}",
                r.error
            );
            continue;
        }
        let ped = match (r.configured_state.as_str(), r.lifted_off.unwrap()) {
            ("loose", true) => "loose_active",
            ("loose", false) => "loose_inactive",
            (_, false) => "normal",
            (_, true) => "normal_lifting",
        };
        let want = match (r.rub.is_empty(), r.rub_contacts) {
            (true, None) => ped.to_string(),
            (false, Some(c)) => {
                let part = if c > 0 { "rub" } else { "rub_inactive" };
                if ped == "normal" {
                    part.to_string()
                } else {
                    format!("{ped}+{part}")
                }
            }
            other => panic!("rub configured vs truth: {other:?}"),
        };
        assert_eq!(r.label, want);
        if let (Some(c), Some(f), Some(p)) = (
            r.rub_contacts,
            r.rub_contact_fraction,
            r.rub_max_penetration_m,
        ) {
            assert_eq!(c > 0, p > 0.0, "{c} contacts, penetration {p:e}");
            assert_eq!(c > 0, f > 0.0);
        }
        for a in rub_axes {
            assert_eq!(r.params[a].is_null(), r.rub.is_empty(), "{a}");
        }
    }
    let t = read_table(&d).unwrap();
    let b = baseline::baseline(&t, &Options::default()).unwrap();
    assert!(b.classes.len() >= 2, "{:?}", b.classes);
    let _ = std::fs::remove_dir_all(&d);
}
