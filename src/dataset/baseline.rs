//! `rotordaq dataset baseline DIR`: how hard a dataset's feature table is.
//!
//! Two yardsticks, both fitted on the train split and scored on the
//! validation and test splits (`docs/datasets.md`, "Benchmark"):
//! - the best **single-feature** rule: per numeric feature, the threshold
//!   (a decision stump: one class below, one above) that classifies the
//!   most train rows; a dataset that one threshold solves is no benchmark;
//! - a **logistic regression** on all features (smartcore's L-BFGS,
//!   L2 penalty [`ALPHA`]), standardized with the train mean and standard
//!   deviation.
//!
//! Everything is deterministic: no random draw, ties broken by order.

use super::table::ident;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// L2 penalty of the logistic regression (on the sum of the train log
/// losses, features standardized): mild for hundreds of rows, and it keeps
/// the weights finite when the train split is separable.
pub const ALPHA: f64 = 1.0;

/// Columns of the feature table that are not features: identity, split,
/// labels and the analyzer's own verdicts.
pub const NOT_FEATURES: [&str; 6] = [
    "run_id",
    "split",
    "label",
    "configured_state",
    "analyzer_loose",
    "analyzer_faults",
];

/// A dataset's feature table, read back: string cells and numbers.
#[derive(Clone, Debug)]
pub struct Table {
    /// The file read (`features.parquet` or `features.csv`).
    pub path: PathBuf,
    /// Column names (the CSV names; a Parquet file's `rotordaq.sources`).
    pub names: Vec<String>,
    /// Rows of cells, as text (numbers in Rust's shortest round-trip form,
    /// `NaN` for a missing value).
    pub rows: Vec<Vec<String>>,
}

impl Table {
    fn col(&self, name: &str) -> Option<usize> {
        self.names
            .iter()
            .position(|n| n == name || ident(n) == name)
    }
}

/// Reads the feature table of dataset `dir`: `features.parquet` when there,
/// else `features.csv`.
pub fn read_table(dir: &Path) -> Result<Table, String> {
    if !dir.is_dir() {
        return Err(format!("{}: not a directory", dir.display()));
    }
    if !dir.join("sweep.json").is_file() && !dir.join("manifest.jsonl").is_file() {
        return Err(format!(
            "{}: not a dataset directory (no sweep.json, no manifest.jsonl)",
            dir.display()
        ));
    }
    let pq = dir.join("features.parquet");
    let csv = dir.join("features.csv");
    if pq.is_file() {
        read_parquet(&pq)
    } else if csv.is_file() {
        read_csv(&csv)
    } else {
        Err(format!(
            "{}: no feature table (features.parquet or features.csv); make the dataset with --features",
            dir.display()
        ))
    }
}

/// Reads a feature table written as CSV.
pub fn read_csv(path: &Path) -> Result<Table, String> {
    let e = |x: csv::Error| format!("{}: {x}", path.display());
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_path(path)
        .map_err(e)?;
    let names: Vec<String> = r.headers().map_err(e)?.iter().map(String::from).collect();
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(e)?;
        rows.push(rec.iter().map(String::from).collect());
    }
    Ok(Table {
        path: path.into(),
        names,
        rows,
    })
}

/// Reads a feature table written as Parquet (`table::write_parquet`); the
/// column names are mapped back to the CSV's through `rotordaq.sources`.
pub fn read_parquet(path: &Path) -> Result<Table, String> {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let e = |x: parquet::errors::ParquetError| format!("{}: {x}", path.display());
    let f = std::fs::File::open(path).map_err(|x| format!("{}: {x}", path.display()))?;
    let reader = SerializedFileReader::new(f).map_err(e)?;
    let meta = reader.metadata().file_metadata();
    let sources: BTreeMap<String, String> = meta
        .key_value_metadata()
        .and_then(|kv| kv.iter().find(|k| k.key == "rotordaq.sources"))
        .and_then(|k| k.value.as_deref())
        .and_then(|v| serde_json::from_str(v).ok())
        .unwrap_or_default();
    let names: Vec<String> = meta
        .schema_descr()
        .columns()
        .iter()
        .map(|c| {
            let n = c.name().to_string();
            sources.get(&n).cloned().unwrap_or(n)
        })
        .collect();
    let mut rows = Vec::new();
    for row in reader.get_row_iter(None).map_err(e)? {
        let row = row.map_err(e)?;
        let cells = row
            .get_column_iter()
            .map(|(_, f)| match f {
                Field::Null => "NaN".to_string(),
                Field::Bool(b) => u8::from(*b).to_string(),
                Field::Double(x) => x.to_string(),
                Field::Float(x) => x.to_string(),
                Field::Long(x) => x.to_string(),
                Field::Int(x) => x.to_string(),
                Field::Str(s) => s.clone(),
                other => other.to_string(),
            })
            .collect();
        rows.push(cells);
    }
    Ok(Table {
        path: path.into(),
        names,
        rows,
    })
}

/// What to fit: the label column and the features (empty: every numeric
/// column but [`NOT_FEATURES`] and the label).
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Label column (default `label`).
    pub label: String,
    /// Feature columns to use (empty: all).
    pub features: Vec<String>,
    /// Only rows of these classes (empty: all), e.g. `loose_active,normal`
    /// to leave out `loose_inactive`, which no signal can tell from
    /// `normal`.
    pub classes: Vec<String>,
}

/// A decision stump on one feature: `x > threshold` gives `above`, else
/// (and for a missing value) `below`.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Stump {
    /// Feature column.
    pub feature: String,
    /// Threshold (midpoint between two train values).
    pub threshold: f64,
    /// Class predicted at or below the threshold, and for a missing value.
    pub below: String,
    /// Class predicted above the threshold.
    pub above: String,
    /// Accuracy on the train split.
    pub train_accuracy: f64,
    /// Accuracy on the validation split (null when it is empty).
    pub validation_accuracy: Option<f64>,
    /// Accuracy on the test split.
    pub test_accuracy: f64,
}

/// Two thresholds on one feature (an interval rule, a depth-2 tree on one
/// feature): `x <= low` (and a missing value) gives `classes[0]`, `low < x
/// <= high` gives `classes[1]`, `x > high` gives `classes[2]`. With three
/// classes it is what "one feature separates the classes" means, which a
/// single threshold cannot show.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Interval {
    /// Feature column.
    pub feature: String,
    /// Lower threshold (midpoint between two train values).
    pub low: f64,
    /// Upper threshold (midpoint between two train values).
    pub high: f64,
    /// Class predicted at or below `low`, between, and above `high`.
    pub classes: Vec<String>,
    /// Accuracy on the train split.
    pub train_accuracy: f64,
    /// Accuracy on the validation split (null when it is empty).
    pub validation_accuracy: Option<f64>,
    /// Accuracy on the test split.
    pub test_accuracy: f64,
}

/// Scores of a classifier on one split.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Scores {
    /// Rows of the split.
    pub rows: usize,
    /// Share of rows classified right.
    pub accuracy: f64,
    /// Mean recall over the classes present in the split.
    pub balanced_accuracy: f64,
    /// Per class (in [`BaselineJson::classes`] order): precision (null
    /// when nothing was predicted as it).
    pub precision: Vec<Option<f64>>,
    /// Per class: recall (null when the split has none of it).
    pub recall: Vec<Option<f64>>,
    /// Confusion matrix: row = true class, column = predicted class.
    pub confusion: Vec<Vec<usize>>,
}

/// `rotordaq dataset baseline DIR --json`.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
#[schemars(title = "rotordaq.DatasetBaseline")]
pub struct BaselineJson {
    /// Always 1.
    #[schemars(extend("const" = 1))]
    pub summary_version: u32,
    /// `dataset baseline`.
    #[schemars(extend("const" = "dataset baseline"))]
    pub command: String,
    pub rotordaq: String,
    /// The feature table read.
    pub table: String,
    /// The label column.
    pub label: String,
    /// Classes, sorted: the order of every per-class list and matrix.
    pub classes: Vec<String>,
    /// Per split (`train`, `validation`, `test`): rows per class.
    pub balance: BTreeMap<String, Vec<usize>>,
    /// Features used (numeric columns).
    pub features: Vec<String>,
    /// Features the logistic regression left out (constant on train).
    pub constant_features: Vec<String>,
    /// One stump per feature, best test accuracy first (ties: train
    /// accuracy, then name).
    pub single_feature: Vec<Stump>,
    /// One interval rule (two thresholds) per feature, best test accuracy
    /// first (ties as for `single_feature`).
    pub two_thresholds: Vec<Interval>,
    /// The logistic regression on the validation split (null when empty).
    pub logistic_validation: Option<Scores>,
    /// The logistic regression on the test split.
    pub logistic_test: Scores,
}

struct Data {
    classes: Vec<String>,
    features: Vec<String>,
    /// Per split: (rows of features, class indices).
    parts: BTreeMap<&'static str, (Vec<Vec<f64>>, Vec<usize>)>,
}

fn prepare(t: &Table, o: &Options) -> Result<Data, String> {
    let p = t.path.display();
    let label = if o.label.is_empty() {
        "label"
    } else {
        &o.label
    };
    let lc = t
        .col(label)
        .ok_or_else(|| format!("{p}: no column `{label}` (the --label key)"))?;
    let sc = t
        .col("split")
        .ok_or_else(|| format!("{p}: no column `split`"))?;
    let num = |c: usize| -> bool {
        t.rows.iter().all(|r| {
            r.get(c)
                .is_some_and(|v| v.is_empty() || v.parse::<f64>().is_ok())
        })
    };
    let cols: Vec<usize> = if o.features.is_empty() {
        (0..t.names.len())
            .filter(|&c| c != lc && !NOT_FEATURES.contains(&t.names[c].as_str()) && num(c))
            .collect()
    } else {
        let mut v = Vec::new();
        for f in &o.features {
            let c = t
                .col(f)
                .ok_or_else(|| format!("{p}: --features: no column `{f}`"))?;
            if c == lc {
                return Err(format!("{p}: --features: `{f}` is the label"));
            }
            if !num(c) {
                return Err(format!("{p}: --features: column `{f}` is not numeric"));
            }
            v.push(c);
        }
        v
    };
    if cols.is_empty() {
        return Err(format!("{p}: no numeric feature column"));
    }
    for c in &o.classes {
        if !t.rows.iter().any(|r| &r[lc] == c) {
            return Err(format!("{p}: --classes: no row has `{label}` = `{c}`"));
        }
    }
    let rows: Vec<(usize, &Vec<String>)> = t
        .rows
        .iter()
        .enumerate()
        .filter(|(_, r)| o.classes.is_empty() || o.classes.contains(&r[lc]))
        .collect();
    let mut classes: Vec<String> = rows.iter().map(|(_, r)| r[lc].clone()).collect();
    classes.sort();
    classes.dedup();
    let mut parts: BTreeMap<&'static str, (Vec<Vec<f64>>, Vec<usize>)> = BTreeMap::new();
    for s in super::split::SPLITS {
        parts.insert(s, (Vec::new(), Vec::new()));
    }
    for &(i, r) in &rows {
        let s = super::split::SPLITS
            .iter()
            .find(|s| **s == r[sc])
            .ok_or_else(|| {
                format!(
                    "{p}: row {}: split `{}`; expected train, validation or test",
                    i + 1,
                    r[sc]
                )
            })?;
        let x = cols
            .iter()
            .map(|&c| r[c].parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        let k = classes.binary_search(&r[lc]).unwrap_or(0);
        let e = parts.entry(s).or_default();
        e.0.push(x);
        e.1.push(k);
    }
    for s in ["train", "test"] {
        if parts[s].1.is_empty() {
            return Err(format!("{p}: the {s} split has no rows"));
        }
    }
    let mut seen: Vec<usize> = parts["train"].1.clone();
    seen.sort();
    seen.dedup();
    if seen.len() < 2 {
        return Err(format!(
            "{p}: label `{label}` has one class (`{}`) in the train split; expected at least 2",
            classes[seen[0]]
        ));
    }
    Ok(Data {
        classes,
        features: cols.iter().map(|&c| t.names[c].clone()).collect(),
        parts,
    })
}

fn key(x: f64) -> f64 {
    if x.is_nan() { f64::NEG_INFINITY } else { x }
}

fn argmax(counts: &[usize]) -> usize {
    // first maximum: ties go to the class first in sorted order
    let mut best = 0;
    for (k, &c) in counts.iter().enumerate() {
        if c > counts[best] {
            best = k;
        }
    }
    best
}

/// The stump on values `x` (NaN: below every threshold) with classes `y`
/// (indices below `k`) that classifies the most rows: (threshold, below
/// class, above class, rows right). Candidate thresholds are the
/// midpoints between consecutive distinct values; ties go to the lowest
/// threshold. None when `x` has one distinct value.
pub fn fit_stump(x: &[f64], y: &[usize], k: usize) -> Option<(f64, usize, usize, usize)> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| key(x[a]).total_cmp(&key(x[b])));
    let mut above = vec![0usize; k];
    for &c in y {
        above[c] += 1;
    }
    let mut below = vec![0usize; k];
    let mut best: Option<(f64, usize, usize, usize)> = None;
    for w in 0..idx.len().saturating_sub(1) {
        let c = y[idx[w]];
        below[c] += 1;
        above[c] -= 1;
        let (lo, hi) = (key(x[idx[w]]), key(x[idx[w + 1]]));
        if lo == hi {
            continue;
        }
        let thr = if lo == f64::NEG_INFINITY {
            f64::NEG_INFINITY
        } else {
            lo + (hi - lo) / 2.0
        };
        let (b, a) = (argmax(&below), argmax(&above));
        let right = below[b] + above[a];
        if best.is_none_or(|bb| right > bb.3) {
            best = Some((thr, b, a, right));
        }
    }
    best
}

/// The interval rule on values `x` (NaN: below every threshold) with
/// classes `y` that classifies the most rows: (low, high, the classes of
/// the three segments, rows right). The thresholds are midpoints between
/// consecutive distinct values, each segment takes its majority class
/// (ties: the class first in sorted order), ties between rules go to the
/// lowest `low`, then the lowest `high`. Exhaustive over every pair of
/// cuts. None when `x` has fewer than three distinct values.
pub fn fit_interval(x: &[f64], y: &[usize], k: usize) -> Option<(f64, f64, [usize; 3], usize)> {
    let n = x.len();
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&a, &b| key(x[a]).total_cmp(&key(x[b])));
    // prefix[w]: rows per class among the w lowest values
    let mut prefix = vec![vec![0usize; k]; n + 1];
    for (w, &i) in idx.iter().enumerate() {
        let (head, tail) = prefix.split_at_mut(w + 1);
        tail[0].copy_from_slice(&head[w]);
        tail[0][y[i]] += 1;
    }
    // cut positions w (between sorted rows w - 1 and w) and thresholds
    let cuts: Vec<(usize, f64)> = (1..n)
        .filter_map(|w| {
            let (lo, hi) = (key(x[idx[w - 1]]), key(x[idx[w]]));
            (lo != hi).then(|| {
                let thr = if lo == f64::NEG_INFINITY {
                    f64::NEG_INFINITY
                } else {
                    lo + (hi - lo) / 2.0
                };
                (w, thr)
            })
        })
        .collect();
    // the majority class of sorted rows a..b and its count (ties: the
    // first class), without allocating in the pair loop
    let seg = |a: usize, b: usize| -> (usize, usize) {
        let mut best = (0, prefix[b][0] - prefix[a][0]);
        for c in 1..k {
            let m = prefix[b][c] - prefix[a][c];
            if m > best.1 {
                best = (c, m);
            }
        }
        best
    };
    let mut best: Option<(f64, f64, [usize; 3], usize)> = None;
    for (i, &(w1, t1)) in cuts.iter().enumerate() {
        let (c0, r0) = seg(0, w1);
        for &(w2, t2) in &cuts[i + 1..] {
            let (c1, r1) = seg(w1, w2);
            let (c2, r2) = seg(w2, n);
            let right = r0 + r1 + r2;
            if best.is_none_or(|b| right > b.3) {
                best = Some((t1, t2, [c0, c1, c2], right));
            }
        }
    }
    best
}

/// Share of rows `x`, `y` that `predict` (on the value, NaN as below
/// every threshold) classifies right.
fn accuracy(x: &[f64], y: &[usize], predict: impl Fn(f64) -> usize) -> f64 {
    let right = x
        .iter()
        .zip(y)
        .filter(|(v, c)| predict(key(**v)) == **c)
        .count();
    right as f64 / y.len() as f64
}

fn interval_accuracy(x: &[f64], y: &[usize], low: f64, high: f64, c: [usize; 3]) -> f64 {
    accuracy(x, y, |v| {
        if v <= low {
            c[0]
        } else if v <= high {
            c[1]
        } else {
            c[2]
        }
    })
}

fn stump_accuracy(x: &[f64], y: &[usize], thr: f64, below: usize, above: usize) -> f64 {
    accuracy(x, y, |v| if v > thr { above } else { below })
}

/// Rules by (test accuracy, train accuracy, feature): best test first,
/// ties by train accuracy, then by name.
fn best_first(a: (f64, f64, &str), b: (f64, f64, &str)) -> std::cmp::Ordering {
    b.0.total_cmp(&a.0)
        .then(b.1.total_cmp(&a.1))
        .then(a.2.cmp(b.2))
}

/// Scores of predictions `pred` against `truth` over `k` classes.
pub fn scores(truth: &[usize], pred: &[usize], k: usize) -> Scores {
    let mut m = vec![vec![0usize; k]; k];
    for (&t, &p) in truth.iter().zip(pred) {
        m[t][p] += 1;
    }
    let n = truth.len();
    let right: usize = (0..k).map(|c| m[c][c]).sum();
    let recall: Vec<Option<f64>> = (0..k)
        .map(|c| {
            let row: usize = m[c].iter().sum();
            (row > 0).then(|| m[c][c] as f64 / row as f64)
        })
        .collect();
    let precision = (0..k)
        .map(|c| {
            let col: usize = (0..k).map(|r| m[r][c]).sum();
            (col > 0).then(|| m[c][c] as f64 / col as f64)
        })
        .collect();
    let present: Vec<f64> = recall.iter().flatten().copied().collect();
    Scores {
        rows: n,
        accuracy: if n > 0 {
            right as f64 / n as f64
        } else {
            f64::NAN
        },
        balanced_accuracy: present.iter().sum::<f64>() / present.len() as f64,
        precision,
        recall,
        confusion: m,
    }
}

/// Rows `x` standardized column by column, the columns `keep` only; a
/// missing value becomes 0 (the train mean).
fn standardize(
    x: &[Vec<f64>],
    mean: &[f64],
    std: &[f64],
    keep: &[usize],
) -> Result<smartcore::linalg::basic::matrix::DenseMatrix<f64>, String> {
    let mut v = Vec::with_capacity(x.len() * keep.len());
    for r in x {
        for &j in keep {
            let z = (r[j] - mean[j]) / std[j];
            v.push(if z.is_finite() { z } else { 0.0 });
        }
    }
    smartcore::linalg::basic::matrix::DenseMatrix::new(x.len(), keep.len(), v, false)
        .map_err(|e| format!("logistic regression: {e}"))
}

/// A logistic regression fitted on standardized train features.
pub struct Logistic {
    mean: Vec<f64>,
    std: Vec<f64>,
    keep: Vec<usize>,
    model: smartcore::linear::logistic_regression::LogisticRegression<
        f64,
        i64,
        smartcore::linalg::basic::matrix::DenseMatrix<f64>,
        Vec<i64>,
    >,
}

impl Logistic {
    /// Fits on rows `x` (NaN allowed: the train mean stands in for it)
    /// with classes `y`; features constant on train are left out.
    pub fn fit(x: &[Vec<f64>], y: &[usize]) -> Result<Self, String> {
        let d = x.first().map_or(0, Vec::len);
        let mut mean = vec![0.0; d];
        let mut std = vec![0.0; d];
        for j in 0..d {
            let v: Vec<f64> = x.iter().map(|r| r[j]).filter(|v| v.is_finite()).collect();
            if v.is_empty() {
                continue;
            }
            let m = v.iter().sum::<f64>() / v.len() as f64;
            mean[j] = m;
            std[j] = (v.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / v.len() as f64).sqrt();
        }
        let keep: Vec<usize> = (0..d)
            .filter(|&j| std[j] > 0.0 && std[j].is_finite())
            .collect();
        if keep.is_empty() {
            return Err("every feature is constant on the train split".into());
        }
        let m = standardize(x, &mean, &std, &keep)?;
        let yy: Vec<i64> = y.iter().map(|&c| c as i64).collect();
        let p = smartcore::linear::logistic_regression::LogisticRegressionParameters::default()
            .with_alpha(ALPHA);
        let model = smartcore::linear::logistic_regression::LogisticRegression::fit(&m, &yy, p)
            .map_err(|e| format!("logistic regression: {e}"))?;
        Ok(Self {
            mean,
            std,
            keep,
            model,
        })
    }

    /// Class index of every row of `x`.
    pub fn predict(&self, x: &[Vec<f64>]) -> Result<Vec<usize>, String> {
        if x.is_empty() {
            return Ok(Vec::new());
        }
        let p = self
            .model
            .predict(&standardize(x, &self.mean, &self.std, &self.keep)?)
            .map_err(|e| format!("logistic regression: {e}"))?;
        Ok(p.into_iter().map(|c| c.max(0) as usize).collect())
    }

    /// Indices of the features left out (constant on train).
    pub fn dropped(&self) -> Vec<usize> {
        (0..self.mean.len())
            .filter(|j| !self.keep.contains(j))
            .collect()
    }
}

/// Both yardsticks on a feature table.
pub fn baseline(t: &Table, o: &Options) -> Result<BaselineJson, String> {
    let d = prepare(t, o)?;
    let k = d.classes.len();
    let (xt, yt) = &d.parts["train"];
    let (xv, yv) = &d.parts["validation"];
    let (xs, ys) = &d.parts["test"];
    let column = |x: &[Vec<f64>], j: usize| -> Vec<f64> { x.iter().map(|r| r[j]).collect() };
    let mut stumps = Vec::new();
    for (j, name) in d.features.iter().enumerate() {
        let Some((thr, b, a, right)) = fit_stump(&column(xt, j), yt, k) else {
            continue;
        };
        stumps.push(Stump {
            feature: name.clone(),
            threshold: thr,
            below: d.classes[b].clone(),
            above: d.classes[a].clone(),
            train_accuracy: right as f64 / yt.len() as f64,
            validation_accuracy: (!yv.is_empty())
                .then(|| stump_accuracy(&column(xv, j), yv, thr, b, a)),
            test_accuracy: stump_accuracy(&column(xs, j), ys, thr, b, a),
        });
    }
    stumps.sort_by(|a, b| {
        best_first(
            (a.test_accuracy, a.train_accuracy, &a.feature),
            (b.test_accuracy, b.train_accuracy, &b.feature),
        )
    });
    let mut intervals = Vec::new();
    for (j, name) in d.features.iter().enumerate() {
        let Some((low, high, c, right)) = fit_interval(&column(xt, j), yt, k) else {
            continue;
        };
        intervals.push(Interval {
            feature: name.clone(),
            low,
            high,
            classes: c.iter().map(|&i| d.classes[i].clone()).collect(),
            train_accuracy: right as f64 / yt.len() as f64,
            validation_accuracy: (!yv.is_empty())
                .then(|| interval_accuracy(&column(xv, j), yv, low, high, c)),
            test_accuracy: interval_accuracy(&column(xs, j), ys, low, high, c),
        });
    }
    intervals.sort_by(|a, b| {
        best_first(
            (a.test_accuracy, a.train_accuracy, &a.feature),
            (b.test_accuracy, b.train_accuracy, &b.feature),
        )
    });
    let lr = Logistic::fit(xt, yt).map_err(|e| format!("{}: {e}", t.path.display()))?;
    let test = scores(ys, &lr.predict(xs)?, k);
    let val = (!yv.is_empty())
        .then(|| lr.predict(xv).map(|p| scores(yv, &p, k)))
        .transpose()?;
    let balance = d
        .parts
        .iter()
        .map(|(s, (_, y))| {
            let mut c = vec![0usize; k];
            for &i in y {
                c[i] += 1;
            }
            (s.to_string(), c)
        })
        .collect();
    Ok(BaselineJson {
        summary_version: 1,
        command: "dataset baseline".into(),
        rotordaq: crate::version_long(),
        table: t.path.display().to_string(),
        label: if o.label.is_empty() {
            "label".into()
        } else {
            o.label.clone()
        },
        constant_features: lr
            .dropped()
            .into_iter()
            .map(|j| d.features[j].clone())
            .collect(),
        classes: d.classes,
        balance,
        features: d.features,
        single_feature: stumps,
        two_thresholds: intervals,
        logistic_validation: val,
        logistic_test: test,
    })
}

fn f3(x: Option<f64>) -> String {
    x.map_or("-".into(), |v| format!("{v:.3}"))
}

/// The short text report (one screen): balance, the top `top` stumps, the
/// logistic regression's scores and its test confusion matrix.
pub fn render(b: &BaselineJson, top: usize) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let w = b.classes.iter().map(String::len).max().unwrap_or(5).max(5);
    let _ = writeln!(
        s,
        "{}: label `{}`, {} features, {} classes",
        b.table,
        b.label,
        b.features.len(),
        b.classes.len()
    );
    let _ = writeln!(s, "class balance (train / validation / test):");
    for (i, c) in b.classes.iter().enumerate() {
        let n = |sp: &str| b.balance.get(sp).map_or(0, |v| v[i]);
        let _ = writeln!(
            s,
            "  {c:<w$} {:>5} {:>5} {:>5}",
            n("train"),
            n("validation"),
            n("test")
        );
    }
    let _ = writeln!(
        s,
        "best single-feature thresholds (learned on train), by test accuracy:"
    );
    let _ = writeln!(
        s,
        "  {:<40} {:>6} {:>6} {:>6}  rule",
        "feature", "train", "val", "test"
    );
    for st in b.single_feature.iter().take(top) {
        let _ = writeln!(
            s,
            "  {:<40} {:>6.3} {:>6} {:>6.3}  {} if > {:.4e}, else {}",
            st.feature,
            st.train_accuracy,
            f3(st.validation_accuracy),
            st.test_accuracy,
            st.above,
            st.threshold,
            st.below
        );
    }
    let _ = writeln!(
        s,
        "best single feature with two thresholds (learned on train), by test accuracy:"
    );
    for iv in b.two_thresholds.iter().take(top.min(3)) {
        let c = |i: usize| iv.classes.get(i).map_or("-", String::as_str);
        let _ = writeln!(
            s,
            "  {:<40} {:>6.3} {:>6} {:>6.3}  {} if <= {:.4e}, {} if <= {:.4e}, else {}",
            iv.feature,
            iv.train_accuracy,
            f3(iv.validation_accuracy),
            iv.test_accuracy,
            c(0),
            iv.low,
            c(1),
            iv.high,
            c(2)
        );
    }
    let lt = &b.logistic_test;
    let _ = writeln!(
        s,
        "logistic regression (smartcore, standardized, L2 {ALPHA}): test accuracy {:.3}, balanced {:.3}{}",
        lt.accuracy,
        lt.balanced_accuracy,
        b.logistic_validation
            .as_ref()
            .map_or(String::new(), |v| format!(
                "; validation {:.3}, balanced {:.3}",
                v.accuracy, v.balanced_accuracy
            ))
    );
    let _ = writeln!(s, "test confusion (rows: true, columns: predicted):");
    let cw = w.max(6);
    let mut head = format!("  {:<w$}", "");
    for c in &b.classes {
        let _ = write!(head, " {c:>cw$}");
    }
    let _ = writeln!(s, "{head}  recall");
    for (i, c) in b.classes.iter().enumerate() {
        let mut line = format!("  {c:<w$}");
        for v in &lt.confusion[i] {
            let _ = write!(line, " {v:>cw$}");
        }
        let _ = writeln!(s, "{line}  {}", f3(lt.recall[i]));
    }
    let mut line = format!("  {:<w$}", "precision");
    for p in &lt.precision {
        let _ = write!(line, " {:>cw$}", f3(*p));
    }
    let _ = writeln!(s, "{line}");
    s
}
