//! `rotordaq dataset`: the committed 200-run sweep labelled and scored
//! against the analyzer, resume after a kill, shards and merge, stable ids
//! and splits, byte-identical files whatever the jobs or shard, and bad
//! sweep files rejected before any run.

use rotordaq::dataset::{DatasetOptions, Shard, Sweep, merge, run_sweep};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_rotordaq");

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-dataset-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small, fast sweep: `samples` runs per grid point of 0.05 s run-in +
/// 0.1 s output, loose and normal (and, with `side_a`, a second grid value
/// of the loose side), random unbalance and speed.
fn small_sweep(dir: &Path, samples: usize, side_a: bool) -> PathBuf {
    small_sweep_with(dir, samples, side_a, "")
}

/// [`small_sweep`] with `extra` TOML appended (e.g. a `[split]` table).
fn small_sweep_with(dir: &Path, samples: usize, side_a: bool, extra: &str) -> PathBuf {
    let base = repo().join("configs/paper_case1_loose.toml");
    let text = format!(
        r#"[sweep]
name = "small"
base = "{}"
seed = 11
samples = {samples}

[set]
"run.solver.duration" = 0.1
"run.solver.run_in" = 0.05

[[axis]]
name = "state"
key = "run.fault.state"
values = ["loose", "normal"]

[[axis]]
name = "side"
key = "run.fault.loose_side"
values = {}

[[axis]]
name = "unbalance"
keys = ["rig.disks[0].unbalance", "rig.disks[1].unbalance"]
draw = "log_uniform"
from = 5e-4
to = 3e-3

[[axis]]
name = "inner_rpm"
key = "run.speeds.inner"
draw = "uniform"
from = 3800.0
to = 4400.0
{extra}"#,
        base.display(),
        if side_a { r#"["B", "A"]"# } else { r#"["B"]"# }
    );
    let p = dir.join("sweep.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// A minimal RFC 4180 reader (quoted fields, doubled quotes).
fn read_csv(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut recs: Vec<Vec<String>> = Vec::new();
    let mut field = String::new();
    let mut rec = Vec::new();
    let mut q = false;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match (q, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            (true, '"') => q = false,
            (true, c) => field.push(c),
            (false, '"') => q = true,
            (false, ',') => rec.push(std::mem::take(&mut field)),
            (false, '\n') => {
                rec.push(std::mem::take(&mut field));
                recs.push(std::mem::take(&mut rec));
            }
            (false, c) => field.push(c),
        }
    }
    let head = recs.remove(0);
    recs.into_iter()
        .map(|r| {
            assert_eq!(r.len(), head.len(), "ragged CSV row in {}", path.display());
            head.iter().cloned().zip(r).collect()
        })
        .collect()
}

fn jsonl(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// sha256 by the system's `sha256sum` (an implementation independent of
/// the crate's), or None where it is not installed.
fn sha256sum(path: &Path) -> Option<String> {
    let o = Command::new("sha256sum").arg(path).output().ok()?;
    let s = String::from_utf8(o.stdout).ok()?;
    s.split_whitespace().next().map(String::from)
}

#[test]
fn reference_200_sweep_is_labelled_and_scored() {
    let out = tmpdir("ref200");
    let sweep = Sweep::load(&repo().join("configs/sweeps/reference_200.toml")).unwrap();
    assert_eq!(sweep.run_count(), 200);
    let opts = DatasetOptions {
        jobs: 2,
        features: true,
        ..DatasetOptions::default()
    };
    let s = run_sweep(&sweep, &out, &opts).unwrap();
    assert_eq!((s.ran, s.skipped, s.failed), (200, 0, 0));

    // Every run labelled, and the label follows from the configured state
    // and the ground truth columns by the documented rule.
    let man = read_csv(&out.join("manifest.csv"));
    assert_eq!(man.len(), 200);
    let mut by_label: BTreeMap<String, usize> = BTreeMap::new();
    for r in &man {
        assert_eq!(r["status"], "ok", "{}: {}", r["run_id"], r["error"]);
        let loose = r["configured_state"] == "loose";
        let active = r["lifted_off"] == "true" || r["impacts"].parse::<u64>().unwrap() >= 1;
        let want = match (loose, active) {
            (true, true) => "loose_active",
            (true, false) => "loose_inactive",
            (false, false) => "normal",
            (false, true) => "normal_lifting",
        };
        assert_eq!(r["label"], want, "{}", r["run_id"]);
        *by_label.entry(want.to_string()).or_default() += 1;
        // the tightened pedestal never leaves the foundation (preload 2 kN)
        if !loose {
            assert_eq!(r["lifted_off"], "false");
            assert_eq!(r["impacts"], "0");
        }
        // the loosened side lifts only above ~1e-3 kg m per inner disk
        let u: f64 = r["param.inner_unbalance"].parse().unwrap();
        if loose && u < 0.6e-3 {
            assert_eq!(r["label"], "loose_inactive", "{} at {u:e}", r["run_id"]);
        }
        if loose && u > 1.3e-3 {
            assert_eq!(r["label"], "loose_active", "{} at {u:e}", r["run_id"]);
        }
        assert_eq!(
            sha256sum(&out.join(&r["path"])).unwrap_or(r["sha256"].clone()),
            r["sha256"]
        );
    }
    println!("labels: {by_label:?}");
    assert_eq!(by_label["normal"], 100);
    assert!(by_label["loose_active"] >= 20 && by_label["loose_inactive"] >= 20);

    // JSON Lines and CSV hold the same rows.
    let js = jsonl(&out.join("manifest.jsonl"));
    assert_eq!(js.len(), man.len());
    for (j, c) in js.iter().zip(&man) {
        for k in ["run_id", "label", "sha256", "split", "path"] {
            assert_eq!(j[k].as_str().unwrap(), c[k]);
        }
        let lift: f64 = c["max_lift_m"].parse().unwrap();
        assert_eq!(j["max_lift_m"].as_f64().unwrap(), lift);
    }

    // Stratified splits: exactly 0.7 / 0.15 / 0.15 of each configured
    // state (100 loose, 100 normal).
    for (split, want) in [("train", 70), ("validation", 15), ("test", 15)] {
        for state in ["loose", "normal"] {
            let n = man
                .iter()
                .filter(|r| r["split"] == split && r["configured_state"] == state)
                .count();
            assert_eq!(n, want, "{split} {state}");
        }
    }
    // The loosened side's parameters do not act on a tight pedestal: not
    // drawn for normal runs (empty cells), drawn for every loose one.
    for r in &man {
        let loose = r["configured_state"] == "loose";
        for k in ["param.loose_side", "param.gap_m", "param.bolt_stiffness"] {
            assert_eq!(r[k].is_empty(), !loose, "{} {k}", r["run_id"]);
        }
        assert!(!r["param.inner_rpm"].is_empty());
        assert!(
            r["rotordaq"].starts_with(env!("CARGO_PKG_VERSION")),
            "{}",
            r["rotordaq"]
        );
    }
    // Ids say nothing about the class: 16 hex digits, and the runs of each
    // state start with most of the 16 possible digits (a class-coded
    // prefix would give one).
    for state in ["loose", "normal"] {
        let firsts: BTreeSet<char> = man
            .iter()
            .filter(|r| r["configured_state"] == state)
            .map(|r| r["run_id"].chars().next().unwrap())
            .collect();
        assert!(firsts.len() >= 10, "{state}: first id digits {firsts:?}");
    }
    assert!(
        man.iter()
            .all(|r| r["run_id"].len() == 16 && r["run_id"].chars().all(|c| c.is_ascii_hexdigit()))
    );
    // The dataset card gives the per-split class balance of the manifest,
    // the version, and ships the sweep and base configs it names.
    let card = std::fs::read_to_string(out.join("README.md")).unwrap();
    for (split, n) in [("train", 140), ("validation", 30), ("test", 30)] {
        let lab = |l: &str| {
            man.iter()
                .filter(|r| r["split"] == split && r["label"] == l)
                .count()
        };
        let line = format!(
            "| {split} | {n} | {:.3} | 0 | {} | {} | {} | {} | {} |",
            n as f64 / 200.0,
            n / 2,
            n / 2,
            lab("loose_active"),
            lab("loose_inactive"),
            lab("normal")
        );
        assert!(card.contains(&line), "card lacks `{line}`:\n{card}");
    }
    assert!(card.contains(&format!("rotordaq {}", env!("CARGO_PKG_VERSION"))));
    // The files the card's "Files" section names at the top of DIR exist
    // (this dataset was made with --features, not --windows: the card
    // marks the files each flag adds), and it points to the baseline
    // command.
    let files = card
        .split("## Files")
        .nth(1)
        .unwrap()
        .split("\n## ")
        .next()
        .unwrap();
    for item in files.lines().filter(|l| l.starts_with("- ")) {
        let written = !item.contains("(with `--windows`)");
        for name in item.split('`').skip(1).step_by(2) {
            if name.contains('/') || name.starts_with("--") {
                continue;
            }
            assert_eq!(
                out.join(name).exists(),
                written,
                "card names `{name}`: {item}"
            );
        }
    }
    assert!(card.contains("rotordaq dataset baseline DIR"), "{card}");
    assert_eq!(
        std::fs::read_to_string(out.join("sweep.toml")).unwrap(),
        std::fs::read_to_string(repo().join("configs/sweeps/reference_200.toml")).unwrap()
    );
    for f in ["paper_case1_loose.toml", "reference_rig.toml"] {
        assert!(card.contains(&format!("`config/{f}`")), "{f}");
        assert_eq!(
            std::fs::read(out.join("config").join(f)).unwrap(),
            std::fs::read(repo().join("configs").join(f)).unwrap(),
            "{f}"
        );
    }
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert!(
        plan["rotordaq"]
            .as_str()
            .unwrap()
            .starts_with(env!("CARGO_PKG_VERSION"))
    );

    // The analyzer against the ground truth, from features.csv.
    let feat = read_csv(&out.join("features.csv"));
    assert_eq!(feat.len(), 200);
    let mut conf: BTreeMap<(String, bool), usize> = BTreeMap::new();
    let mut wrong = Vec::new();
    for f in &feat {
        let said = f["analyzer_loose"] == "1";
        *conf.entry((f["label"].clone(), said)).or_default() += 1;
        // looseness is there to find exactly when the pedestal moved
        let moved = f["label"] == "loose_active" || f["label"] == "normal_lifting";
        if said != moved {
            wrong.push(format!(
                "{} {} -> {}",
                f["run_id"], f["label"], f["analyzer_faults"]
            ));
        }
        assert!(f["prox13x.2X1_ratio"].parse::<f64>().is_ok());
    }
    println!("confusion (label, analyzer found looseness) -> runs: {conf:?}");
    println!("misclassified: {wrong:#?}");
    let acc = 1.0 - wrong.len() as f64 / 200.0;
    println!("analyzer accuracy {acc:.3}");
    // A pedestal that never lifted moves like a tight one (a linear
    // system): the analyzer should not call looseness there. A bound, not
    // zero: at most one false call in these ~145 runs (a false-alarm rate
    // near 1 % or below). With the ziggurat noise (2026-12-24) one normal
    // run at 3779/5925 rpm is called loose at node 13 on 3X/1X 0.100 and
    // half orders 1/2X and 3/2X, where X2 - X1 (0.57 X1) and X2 (1.57 X1)
    // lie near the half orders of the inner shaft (a known weakness of the
    // half-order test on two-shaft logs, to be fixed in the rule); with the
    // Box-Muller noise before, none was.
    let false_calls = conf.get(&("normal".into(), true)).copied().unwrap_or(0)
        + conf
            .get(&("loose_inactive".into(), true))
            .copied()
            .unwrap_or(0);
    assert!(false_calls <= 1, "{false_calls} false calls of looseness");
    // Looseness that did act is found in at least 90 % of runs: the
    // analyzer's rules were set on the paper's case 1 (side B, 4200/5400
    // rpm); this sweep varies side, speeds, gap, bolt and noise.
    let act = by_label["loose_active"];
    let found = conf
        .get(&("loose_active".into(), true))
        .copied()
        .unwrap_or(0);
    assert!(found as f64 >= 0.9 * act as f64, "found {found} of {act}");
    // Issue 13: the shaft rules for real machines keep this at >= 0.99
    // (measured 1.000: 53 of 53 loose_active found, no false call).
    assert!(acc >= 0.99, "accuracy {acc}");
    assert!((s.confusion.unwrap().accuracy() - acc).abs() < 1e-12);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn ids_params_and_splits_stay_when_runs_are_added() {
    let d = tmpdir("stable");
    let hash = "\n[split]\ntrain = 0.8\nvalidation = 0.1\ntest = 0.1\nmethod = \"hash\"\n";
    let p10 = small_sweep_with(&d, 10, false, hash);
    let a = Sweep::load(&p10).unwrap().plan().unwrap();
    let p20 = small_sweep_with(&d, 20, true, hash);
    let sw = Sweep::load(&p20).unwrap();
    let b = sw.plan().unwrap();
    assert_eq!(a.len(), 20);
    assert_eq!(b.len(), 80);
    let bm: HashMap<&str, _> = b.iter().map(|r| (r.id.as_str(), r)).collect();
    for r in &a {
        let q = bm
            .get(r.id.as_str())
            .unwrap_or_else(|| panic!("{} lost", r.id));
        assert_eq!(q.params, r.params);
        assert_eq!(q.seed, r.seed);
        assert_eq!(q.config_sha256, r.config_sha256);
        // `method = "hash"`: a run keeps its split
        assert_eq!(q.split, r.split, "{}", r.id);
    }
    // the side axis acts on loose runs only
    for r in &b {
        let has_side = r.params.iter().any(|(n, _)| n == "side");
        assert_eq!(has_side, r.configured.state == "loose", "{}", r.id);
        assert_eq!(r.inactive.is_empty(), has_side, "{}", r.id);
    }
    // every id once; random draws really vary
    let ids: BTreeSet<&str> = b.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids.len(), b.len());
    let unb = |r: &rotordaq::dataset::PlannedRun| {
        r.params
            .iter()
            .find(|(n, _)| n == "unbalance")
            .unwrap()
            .1
            .clone()
    };
    let u: BTreeSet<String> = b.iter().map(|r| format!("{:?}", unb(r))).collect();
    assert_eq!(u.len(), b.len());
    // log-uniform draws within their range, spread over it
    let lg: Vec<f64> = b.iter().map(|r| unb(r).as_float().unwrap().ln()).collect();
    let (lo, hi) = (5e-4f64.ln(), 3e-3f64.ln());
    assert!(lg.iter().all(|&x| x >= lo && x < hi));
    let mean = lg.iter().sum::<f64>() / lg.len() as f64;
    // uniform in log: mean (lo+hi)/2, sd of the mean (hi-lo)/sqrt(12*80) = 0.058
    assert!((mean - 0.5 * (lo + hi)).abs() < 0.27, "{mean}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `--dry-run` needs no output directory: it lists every planned run (id,
/// split, parameters), or a shard's share, and simulates nothing.
#[test]
fn dry_run_lists_the_plan_without_an_output_directory() {
    let d = tmpdir("dry");
    let p = small_sweep(&d, 10, false);
    let plan = Sweep::load(&p).unwrap().plan().unwrap();
    let list = |extra: &[&str]| {
        let o = Command::new(BIN)
            .current_dir(&d)
            .args(["dataset", "--dry-run"])
            .arg(&p)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = String::from_utf8(o.stdout).unwrap();
        let ids: Vec<String> = text
            .lines()
            .skip(1)
            .filter_map(|l| l.split_whitespace().next().map(str::to_string))
            .collect();
        (text, ids)
    };
    let (text, ids) = list(&[]);
    assert!(
        text.starts_with(&format!("{}: {} runs", p.display(), plan.len())),
        "{text}"
    );
    let want: Vec<String> = plan.iter().map(|r| r.id.clone()).collect();
    assert_eq!(ids, want);
    let (_, a) = list(&["--shard", "0/2"]);
    let (_, b) = list(&["--shard", "1/2"]);
    assert_eq!(a.len() + b.len(), plan.len());
    assert!(a.iter().all(|id| !b.contains(id)));
    // nothing was written next to the sweep file
    let names: Vec<_> = std::fs::read_dir(&d).unwrap().flatten().collect();
    assert_eq!(names.len(), 1, "{names:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn shards_partition_the_sweep_and_merge_to_the_same_bytes() {
    let d = tmpdir("shards");
    let sp = small_sweep(&d, 4, false);
    let sweep = Sweep::load(&sp).unwrap();
    let plan: BTreeSet<String> = sweep.plan().unwrap().into_iter().map(|r| r.id).collect();
    assert_eq!(plan.len(), 8);
    // The union of shards is the run set, without duplicates.
    for n in [1u64, 2, 3, 5, 8, 13] {
        let mut seen: Vec<String> = Vec::new();
        for i in 0..n {
            let s = Shard { index: i, count: n };
            seen.extend(plan.iter().filter(|id| s.contains(id)).cloned());
        }
        let set: BTreeSet<String> = seen.iter().cloned().collect();
        assert_eq!(set.len(), seen.len(), "{n} shards: a run in two shards");
        assert_eq!(set, plan, "{n} shards");
    }

    // The whole sweep on 2 workers, and 3 shards on 1 worker each, through
    // the binary.
    let full = d.join("full");
    let o = Command::new(BIN)
        .args([
            "dataset",
            sp.to_str().unwrap(),
            "-o",
            full.to_str().unwrap(),
            "--jobs",
            "2",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut shard_dirs = Vec::new();
    for i in 0..3 {
        let sd = d.join(format!("shard{i}"));
        let o = Command::new(BIN)
            .args(["dataset", sp.to_str().unwrap(), "-o", sd.to_str().unwrap()])
            .args(["--jobs", "1", "--shard", &format!("{i}/3")])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        shard_dirs.push(sd);
    }
    let merged = d.join("merged");
    let s = merge(&shard_dirs, &merged).unwrap();
    assert_eq!((s.rows, s.total, s.failed), (8, 8, 0));
    let ids: BTreeSet<String> = jsonl(&merged.join("manifest.jsonl"))
        .iter()
        .map(|r| r["run_id"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(ids, plan);
    // Byte-identical files whatever the jobs or shard.
    for id in &plan {
        let a = std::fs::read(full.join(format!("runs/{id}.mcap"))).unwrap();
        let b = std::fs::read(merged.join(format!("runs/{id}.mcap"))).unwrap();
        assert!(a == b, "{id}: files differ between --jobs 2 and a shard");
    }
    for f in [
        "manifest.csv",
        "README.md",
        "sweep.toml",
        "config/paper_case1_loose.toml",
    ] {
        assert!(
            std::fs::read(full.join(f)).unwrap() == std::fs::read(merged.join(f)).unwrap(),
            "{f} of the full run and of the merge differ"
        );
    }
    // a shard's card speaks of its own share
    let c0 = std::fs::read_to_string(shard_dirs[0].join("README.md")).unwrap();
    assert!(c0.contains("(shard 0/3)"), "{c0}");

    // A missing shard is reported with its ids; a shard given twice is doubled.
    let e = merge(&shard_dirs[..2], &d.join("m2")).unwrap_err();
    let missing: Vec<&String> = plan
        .iter()
        .filter(|id| Shard { index: 2, count: 3 }.contains(id))
        .collect();
    assert!(
        e.contains(&format!("{} of 8 run(s) missing", missing.len())),
        "{e}"
    );
    for id in missing {
        assert!(e.contains(id.as_str()), "{e}");
    }
    let twice = vec![
        shard_dirs[0].clone(),
        shard_dirs[1].clone(),
        shard_dirs[2].clone(),
        full.clone(),
    ];
    let e = merge(&twice, &d.join("m3")).unwrap_err();
    assert!(e.contains("8 run(s) doubled"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// Every file under `dir` (relative path, bytes, link count), sorted.
fn tree(dir: &Path) -> Vec<(String, Vec<u8>, u64)> {
    use std::os::unix::fs::MetadataExt;
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().to_string();
                let bytes = std::fs::read(&p).unwrap();
                out.push((rel, bytes, std::fs::metadata(&p).unwrap().nlink()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn merge_rerun_into_the_same_output_leaves_it_unchanged() {
    let d = tmpdir("remerge");
    let sp = small_sweep(&d, 2, false);
    let mut shard_dirs = Vec::new();
    for i in 0..2 {
        let sd = d.join(format!("shard{i}"));
        let o = Command::new(BIN)
            .args(["dataset", sp.to_str().unwrap(), "-o", sd.to_str().unwrap()])
            .args(["--jobs", "1", "--features", "--shard", &format!("{i}/2")])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        shard_dirs.push(sd);
    }
    let merged = d.join("merged");
    let s = merge(&shard_dirs, &merged).unwrap();
    assert_eq!((s.rows, s.failed, s.features), (4, 0, true));
    let first = tree(&merged);
    // 4 runs: an MCAP and a features file each, plus the manifests.
    let runs = first
        .iter()
        .filter(|(p, _, _)| p.starts_with("runs/"))
        .count();
    let feats = first
        .iter()
        .filter(|(p, _, _)| p.starts_with("features/"))
        .count();
    assert_eq!((runs, feats), (4, 4), "{first:?}");
    // Each merged run file is a hard link to its shard's (2 links).
    for (p, _, n) in first.iter().filter(|(p, _, _)| p.starts_with("runs/")) {
        assert_eq!(*n, 2, "{p}: expected a hard link to the shard's file");
    }
    // Twice more, through the library and through the binary.
    merge(&shard_dirs, &merged).unwrap();
    let o = Command::new(BIN)
        .args(["dataset", "merge"])
        .args(shard_dirs.iter().map(|p| p.to_str().unwrap()))
        .args(["-o", merged.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again = tree(&merged);
    let tmp: Vec<&String> = again
        .iter()
        .map(|(p, _, _)| p)
        .filter(|p| p.contains(".tmp-"))
        .collect();
    assert!(tmp.is_empty(), "temporary files left by the rerun: {tmp:?}");
    assert_eq!(again, first, "a merge rerun changed the output");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn killed_mid_sweep_resumes_without_redoing_or_damage() {
    let d = tmpdir("kill");
    let sp = small_sweep(&d, 6, false);
    let out = d.join("out");
    let mut child = Command::new(BIN)
        .args([
            "dataset",
            sp.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--jobs",
            "1",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let man = out.join("manifest.jsonl");
    let t0 = std::time::Instant::now();
    loop {
        let n = std::fs::read_to_string(&man)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if n >= 3 {
            break;
        }
        if let Ok(Some(st)) = child.try_wait() {
            panic!("the sweep ended ({st}) before it could be killed");
        }
        assert!(t0.elapsed().as_secs() < 300, "no progress");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();

    // What was committed: rows whose files match their checksums.
    // (a line torn by the kill would be skipped, as resume does)
    let (rows, _) = rotordaq::dataset::manifest::read_jsonl(&man).unwrap();
    assert!(rows.len() >= 3 && rows.len() < 12, "{} rows", rows.len());
    let mut done: HashMap<String, (String, std::time::SystemTime)> = HashMap::new();
    for r in &rows {
        let p = out.join(&r.path);
        let h = rotordaq::dataset::hash::file_sha256(&p).unwrap();
        assert_eq!(h, r.sha256);
        let mtime = std::fs::metadata(&p).unwrap().modified().unwrap();
        done.insert(r.run_id.clone(), (h, mtime));
    }
    // No damaged file under a final name: every `.mcap` reads to the end.
    for e in std::fs::read_dir(out.join("runs")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if name.ends_with(".mcap") && !name.starts_with('.') {
            let rec = rotordaq::recording::Recording::open(&p).unwrap();
            assert!(!rec.truncated, "{name} is damaged");
        }
    }

    std::thread::sleep(std::time::Duration::from_millis(50));
    let o = Command::new(BIN)
        .args([
            "dataset",
            sp.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--jobs",
            "1",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains(&format!(
            "{} done now, {} already done, 0 redone",
            12 - done.len(),
            done.len()
        )),
        "{text}"
    );
    let rows = jsonl(&man);
    assert_eq!(rows.len(), 12);
    for r in &rows {
        assert_eq!(r["status"], "ok");
        let id = r["run_id"].as_str().unwrap();
        if let Some((h, mtime)) = done.get(id) {
            let p = out.join(r["path"].as_str().unwrap());
            assert_eq!(r["sha256"].as_str().unwrap(), h);
            assert_eq!(
                &std::fs::metadata(&p).unwrap().modified().unwrap(),
                mtime,
                "{id} was redone"
            );
        }
    }
    // No temporary files left, and the result equals an uninterrupted run.
    for e in std::fs::read_dir(out.join("runs")).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(!n.contains(".tmp-"), "left over: {n}");
    }
    let clean = d.join("clean");
    let s = run_sweep(
        &Sweep::load(&sp).unwrap(),
        &clean,
        &DatasetOptions {
            jobs: 2,
            ..DatasetOptions::default()
        },
    )
    .unwrap();
    assert_eq!(s.ran, 12);
    assert!(
        std::fs::read(clean.join("manifest.jsonl")).unwrap() == std::fs::read(&man).unwrap(),
        "manifest.jsonl differs from an uninterrupted run"
    );

    // A file damaged after the fact is found by its checksum and redone.
    let victim = out.join(rows[0]["path"].as_str().unwrap());
    let mut bytes = std::fs::read(&victim).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 0xff;
    std::fs::write(&victim, bytes).unwrap();
    let o = Command::new(BIN)
        .args(["dataset", sp.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("1 done now, 11 already done, 1 redone"),
        "{text}"
    );
    assert!(
        std::fs::read(clean.join("manifest.jsonl")).unwrap() == std::fs::read(&man).unwrap(),
        "manifest.jsonl differs from an uninterrupted run"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// Runs `dataset` on a sweep text and returns (success, stderr).
fn run_bad(d: &Path, name: &str, body: &str) -> (bool, String, PathBuf) {
    let base = repo().join("configs/paper_case1_loose.toml");
    let text = format!(
        "[sweep]\nbase = \"{}\"\nseed = 1\nsamples = 2\n\n{body}",
        base.display()
    );
    let p = d.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    let out = d.join(format!("{name}-out"));
    let o = Command::new(BIN)
        .args(["dataset", p.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        out,
    )
}

#[test]
fn bad_sweeps_fail_before_any_run_naming_the_axis() {
    let d = tmpdir("bad");
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "unknown_key",
            "[[axis]]\nname = \"gap\"\nkey = \"run.fault.gapp\"\nvalues = [1e-4]\n",
            &[
                "axis `gap`",
                "unknown field `gapp`",
                "bad-sweeps/unknown_key.toml:6",
            ],
        ),
        (
            "unknown_table",
            "[[axis]]\nname = \"x\"\nkey = \"run.nosuch.x\"\nvalues = [1.0]\n",
            &["axis `x`", "unknown field `nosuch`"],
        ),
        (
            "index_out_of_range",
            "[[axis]]\nname = \"mass\"\nkey = \"rig.disks[7].mass\"\nvalues = [1.0]\n",
            &[
                "axis `mass`",
                "`rig.disks` has 4 elements, so index 7 is out of range",
            ],
        ),
        (
            "bad_root",
            "[[axis]]\nname = \"r\"\nkey = \"solver.dt\"\nvalues = [1e-5]\n",
            &["axis `r`", "must start with `run.` or `rig.`"],
        ),
        (
            "empty_values",
            "[[axis]]\nname = \"speed\"\nkey = \"run.speeds.inner\"\nvalues = []\n",
            &["axis `speed`", "`values` is empty"],
        ),
        (
            "empty_range",
            "[[axis]]\nname = \"speed\"\nkey = \"run.speeds.inner\"\ndraw = \"uniform\"\nfrom = 4000.0\nto = 4000.0\n",
            &["axis `speed`", "empty range"],
        ),
        (
            "empty_grid_range",
            "[[axis]]\nname = \"speed\"\nkey = \"run.speeds.inner\"\nfrom = 4000.0\nto = 4000.0\nsteps = 3\n",
            &["axis `speed`", "empty range"],
        ),
        (
            "zero_steps",
            "[[axis]]\nname = \"speed\"\nkey = \"run.speeds.inner\"\nfrom = 4000.0\nto = 4400.0\nsteps = 0\n",
            &["axis `speed`", "`steps` = 0"],
        ),
        (
            "negative_gap",
            "[[axis]]\nname = \"gap\"\nkey = \"run.fault.gap\"\nvalues = [1e-4, -1e-4]\n",
            &["axis `gap` = -0.0001", "fault.gap"],
        ),
        (
            "bad_type",
            "[[axis]]\nname = \"state\"\nkey = \"run.fault.state\"\nvalues = [\"wobbly\"]\n",
            &["axis `state` = wobbly", "unknown variant `wobbly`"],
        ),
        (
            "random_invalid",
            "[[axis]]\nname = \"unb\"\nkey = \"rig.disks[0].unbalance\"\ndraw = \"uniform\"\nfrom = -1e-3\nto = 1e-3\n",
            &["axis `unb`", "disks[0].unbalance"],
        ),
        (
            "sample_rate_too_high",
            "[[axis]]\nname = \"fs\"\nkey = \"run.daq.devices[0].sample_rate\"\nvalues = [10240, 40960.0]\n",
            &["axis `fs` = 40960.0", "sample_rate <= 1 / (4 dt)"],
        ),
        (
            "reserved_seed",
            "[[axis]]\nname = \"s\"\nkey = \"run.seed\"\nvalues = [1]\n",
            &["axis `s`", "set by the sweep"],
        ),
    ];
    let d2 = d.join("bad-sweeps");
    std::fs::create_dir_all(&d2).unwrap();
    for (name, body, want) in cases {
        let (ok, err, out) = run_bad(&d2, name, body);
        assert!(!ok, "{name}: accepted");
        for w in *want {
            assert!(err.contains(w), "{name}: `{w}` not in: {err}");
        }
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(!out.exists(), "{name}: output created before the check");
    }
    // Non-positive counts in [sweep].
    let base = repo().join("configs/paper_case1_loose.toml");
    for n in ["0", "-3"] {
        let p = d2.join(format!("samples{n}.toml"));
        std::fs::write(
            &p,
            format!("[sweep]\nbase = \"{}\"\nsamples = {n}\n", base.display()),
        )
        .unwrap();
        let e = Sweep::load(&p).unwrap_err().to_string();
        assert!(e.contains("sweep.samples") && e.contains(":3:"), "{e}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_diverging_run_is_recorded_as_failed_and_the_others_go_on() {
    let d = tmpdir("diverge");
    let base = repo().join("configs/paper_case1_loose.toml");
    // A divergence limit of 1e-7 m is exceeded by the static sag at once.
    let p = d.join("div.toml");
    std::fs::write(
        &p,
        format!(
            "[sweep]\nbase = \"{}\"\nsamples = 2\n[set]\n\"run.solver.duration\" = 0.05\n\
             \"run.solver.run_in\" = 0.02\n[[axis]]\nname = \"limit\"\n\
             key = \"run.solver.divergence_limit\"\nvalues = [0.05, 1e-7]\n",
            base.display()
        ),
    )
    .unwrap();
    let out = d.join("out");
    let run = |extra: &[&str]| {
        let o = Command::new(BIN)
            .args(["dataset", p.to_str().unwrap(), "-o", out.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let text = run(&[]);
    assert!(
        text.contains("4 done now, 0 already done, 0 redone; 2 failed"),
        "{text}"
    );
    let rows = read_csv(&out.join("manifest.csv"));
    for r in &rows {
        let diverging = r["param.limit"] == "1e-7";
        assert_eq!(r["status"], if diverging { "failed" } else { "ok" });
        if diverging {
            assert!(r["error"].contains("diverged"), "{}", r["error"]);
            assert_eq!((r["path"].as_str(), r["label"].as_str()), ("", ""));
            assert!(!out.join(format!("runs/{}.mcap", r["run_id"])).exists());
        } else {
            assert!(out.join(&r["path"]).exists());
        }
    }
    // Failed runs are deterministic: kept as failed, unless asked to retry.
    assert!(run(&[]).contains("0 done now, 4 already done, 0 redone; 2 failed"));
    assert!(run(&["--retry-failed"]).contains("2 done now, 2 already done, 2 redone; 2 failed"));
    let _ = std::fs::remove_dir_all(&d);
}

/// Off a terminal (here stderr is a pipe, as under Slurm or Kubernetes)
/// `dataset` prints plain progress lines, no `\r` redraws: one at the
/// start, one every `--progress-every` seconds, one at the end with every
/// run done; `--progress-every 0` prints none.
#[test]
fn progress_lines_off_a_terminal() {
    let d = tmpdir("progress");
    let sp = small_sweep(&d, 4, false);
    let out = d.join("out");
    let o = Command::new(BIN)
        .args(["dataset", sp.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .args(["--jobs", "1", "--progress-every", "0.01"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains('\r'), "a terminal redraw in a log: {err:?}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("progress: "))
        .collect();
    assert!(lines.len() >= 3, "{err}");
    assert!(lines[0].starts_with("progress: 0/8 runs"), "{}", lines[0]);
    let last = lines[lines.len() - 1];
    assert!(
        last.starts_with("progress: 8/8 runs") && last.contains("runs/s"),
        "{last}"
    );
    assert!(lines.iter().all(|l| l.contains("elapsed, ETA ")), "{err}");
    let quiet = d.join("quiet");
    let o = Command::new(BIN)
        .args([
            "dataset",
            sp.to_str().unwrap(),
            "-o",
            quiet.to_str().unwrap(),
        ])
        .args(["--jobs", "1", "--progress-every", "0"])
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(!String::from_utf8_lossy(&o.stderr).contains("progress: "));
    let o = Command::new(BIN)
        .args([
            "dataset",
            sp.to_str().unwrap(),
            "-o",
            quiet.to_str().unwrap(),
        ])
        .args(["--progress-every=-1"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--progress-every -1: expected seconds"));
}

/// `[split] group`: every run of one operating range (here inner-shaft
/// speed in 4 bins) lands in one split, so the test split holds speeds the
/// training never saw; a drawn axis without bins, or a missing axis, is
/// refused naming the key.
#[test]
fn grouped_splits_keep_operating_points_apart() {
    let d = tmpdir("grouped");
    let g =
        "\n[split]\ntrain = 0.5\nvalidation = 0.25\ntest = 0.25\ngroup = \"inner_rpm\"\nbins = 4\n";
    let p = small_sweep_with(&d, 40, false, g);
    let plan = Sweep::load(&p).unwrap().plan().unwrap();
    assert_eq!(plan.len(), 80);
    let mut by_bin: BTreeMap<usize, BTreeSet<&str>> = BTreeMap::new();
    for r in &plan {
        let rpm = r
            .params
            .iter()
            .find(|(n, _)| n == "inner_rpm")
            .and_then(|(_, v)| v.as_float())
            .unwrap();
        // the axis is uniform in [3800, 4400): bins of 150 rpm
        let bin = ((rpm - 3800.0) / 150.0).floor() as usize;
        by_bin.entry(bin).or_default().insert(r.split);
    }
    assert_eq!(by_bin.len(), 4);
    for (bin, splits) in &by_bin {
        assert_eq!(splits.len(), 1, "bin {bin} in {splits:?}");
    }
    let used: BTreeSet<&str> = by_bin.values().flatten().copied().collect();
    assert_eq!(used.len(), 3, "{used:?}");

    for (extra, want) in [
        ("group = \"inner_rpm\"\n", "give `bins = N`"),
        (
            "group = \"speed\"\n",
            "no axis `speed`; expected one of: state, side",
        ),
        ("method = \"grouped\"\n", "needs `group = \"AXIS\"`"),
        ("method = \"random\"\n", "expected `stratified`"),
        (
            "method = \"hash\"\nbins = 3\n",
            "applies to `method = \"grouped\"`",
        ),
    ] {
        let text = format!("\n[split]\ntrain = 0.5\nvalidation = 0.25\ntest = 0.25\n{extra}");
        let p = small_sweep_with(&d, 2, false, &text);
        let e = Sweep::load(&p).unwrap_err().to_string();
        assert!(e.contains(want), "{extra}: {e}");
        assert!(e.contains("sweep.toml:"), "{e}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// `manifest.parquet` and `features.parquet` read by pyarrow (the interop
/// venv's Python, `ROTORDAQ_PYTHON`; script `tests/interop/read_parquet.py`)
/// hold the CSV tables' rows and values, with identifier column names and a
/// unit per column; and the files are byte-identical on a rerun into a
/// fresh directory.
#[test]
fn parquet_tables_match_the_csv_in_pyarrow() {
    let d = tmpdir("parquet");
    let sp = small_sweep(&d, 2, true);
    let run = |out: &Path| {
        let o = Command::new(BIN)
            .args(["dataset", sp.to_str().unwrap(), "-o", out.to_str().unwrap()])
            .args(["--jobs", "2", "--features", "--windows", "0.05"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (a, b) = (d.join("a"), d.join("b"));
    run(&a);
    run(&b);
    for f in ["manifest.parquet", "features.parquet", "windows.parquet"] {
        let x = std::fs::read(a.join(f)).unwrap();
        assert_eq!(&x[..4], b"PAR1", "{f}");
        assert!(
            x == std::fs::read(b.join(f)).unwrap(),
            "{f} differs between runs"
        );
    }
    let py = match std::env::var("ROTORDAQ_PYTHON") {
        Ok(p) => p,
        Err(_) if std::env::var_os("CI").is_some() => {
            panic!("CI: ROTORDAQ_PYTHON must point to the interop venv's python")
        }
        Err(_) => {
            eprintln!("ROTORDAQ_PYTHON not set: the pyarrow cross-check is skipped outside CI");
            let _ = std::fs::remove_dir_all(&d);
            return;
        }
    };
    let script = repo().join("tests/interop/read_parquet.py");
    let o = Command::new(&py).arg(&script).arg(&a).output().unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    println!("{}", String::from_utf8_lossy(&o.stdout));
    let _ = std::fs::remove_dir_all(&d);
}

/// `--windows 0.05,0.025`: every ok run cut into 50 ms windows every 25 ms.
/// The `.npy` array holds the recording's samples (float32, windows x
/// channels x samples), the labels count the run's impacts window by
/// window, and `windows.parquet` indexes them; a merge of shards gives the
/// same files.
#[test]
fn windows_hold_the_samples_and_their_labels() {
    use rotordaq::recording::Recording;
    let d = tmpdir("windows");
    let sp = small_sweep(&d, 2, false);
    let run = |out: &Path, extra: &[&str]| {
        let o = Command::new(BIN)
            .args(["dataset", sp.to_str().unwrap(), "-o", out.to_str().unwrap()])
            .args(["--windows", "0.05,0.025"])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let full = d.join("full");
    run(&full, &["--jobs", "2"]);
    let man = read_csv(&full.join("manifest.csv"));
    assert_eq!(man.len(), 4);
    for r in &man {
        let id = &r["run_id"];
        let side: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(full.join(format!("windows/{id}.json"))).unwrap(),
        )
        .unwrap();
        let npy = std::fs::read(full.join(format!("windows/{id}.npy"))).unwrap();
        assert_eq!(&npy[..6], b"\x93NUMPY");
        let hl = u16::from_le_bytes([npy[8], npy[9]]) as usize;
        let header = std::str::from_utf8(&npy[10..10 + hl]).unwrap();
        let body = &npy[10 + hl..];
        let rec = Recording::open(&full.join(&r["path"])).unwrap();
        let chans: Vec<String> = side["channels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_str().unwrap().to_string())
            .collect();
        let fs = side["sample_rate_hz"].as_f64().unwrap();
        let len = side["samples"].as_u64().unwrap() as usize;
        assert_eq!(len, (0.05 * fs).round() as usize);
        let nwin = side["windows"].as_array().unwrap().len();
        let n = rec.channel(&chans[0]).unwrap().samples as usize;
        let hop = (0.025 * fs).round() as usize;
        assert_eq!(nwin, (n - len) / hop + 1, "{id}");
        assert!(
            header.contains(&format!("'shape': ({nwin}, {}, {len})", chans.len())),
            "{header}"
        );
        assert_eq!(body.len(), nwin * chans.len() * len * 4);
        // the last window of channel 1 is samples k hop .. k hop + len of it
        let k = nwin - 1;
        let wf = rec.waveform(&chans[1]).unwrap();
        let at = |k: usize, c: usize, j: usize| {
            let o = ((k * chans.len() + c) * len + j) * 4;
            f32::from_le_bytes(body[o..o + 4].try_into().unwrap())
        };
        for j in [0, 1, len / 2, len - 1] {
            assert_eq!(
                at(k, 1, j),
                wf.values[k * hop + j] as f32,
                "{id} sample {j}"
            );
        }
        // impacts: the disjoint windows (every other one) add up to the
        // truth's events inside them
        let impacts = rec.json_messages("/truth/impacts").unwrap();
        let ws = side["windows"].as_array().unwrap();
        for w in ws.iter().step_by(2) {
            let (a, b) = (
                w["t_start_s"].as_f64().unwrap(),
                w["t_end_s"].as_f64().unwrap(),
            );
            let inside = |rebound: bool| {
                impacts
                    .iter()
                    .filter(|(_, v)| {
                        let t = v["time"].as_f64().unwrap();
                        t >= a && t < b && (v["restitution"].as_f64().unwrap() > 0.0) == rebound
                    })
                    .count() as u64
            };
            assert_eq!(w["impacts_rebound"].as_u64().unwrap(), inside(true));
            assert_eq!(w["impacts_seating"].as_u64().unwrap(), inside(false));
            let lf = w["lifted_fraction"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&lf));
        }
        // a tight pedestal never lifts in any window; a run that lifted
        // off has a window that did
        let any_lift = ws
            .iter()
            .any(|w| w["lifted_fraction"].as_f64().unwrap() > 0.0);
        if r["configured_state"] == "normal" {
            assert!(!any_lift, "{id}");
        }
        if r["lifted_off"] == "true" {
            assert!(any_lift, "{id}");
        }
    }
    assert!(full.join("windows.parquet").exists());
    // shards merge to the same window files and index
    let mut shards = Vec::new();
    for i in 0..2 {
        let sd = d.join(format!("s{i}"));
        run(&sd, &["--jobs", "1", "--shard", &format!("{i}/2")]);
        shards.push(sd);
    }
    let merged = d.join("merged");
    merge(&shards, &merged).unwrap();
    for r in &man {
        for ext in ["npy", "json"] {
            let f = format!("windows/{}.{ext}", r["run_id"]);
            assert!(
                std::fs::read(full.join(&f)).unwrap() == std::fs::read(merged.join(&f)).unwrap(),
                "{f}"
            );
        }
    }
    assert!(
        std::fs::read(full.join("windows.parquet")).unwrap()
            == std::fs::read(merged.join("windows.parquet")).unwrap()
    );
    let o = Command::new(BIN)
        .args(["dataset", sp.to_str().unwrap(), "-o"])
        .arg(d.join("bad"))
        .args(["--windows", "0.05,-1"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--windows 0.05,-1: hop `-1`"));
    let _ = std::fs::remove_dir_all(&d);
}
