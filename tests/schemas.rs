//! The JSON Schemas in `schemas/` generated from the types
//! (`rotordaq::schemas::all`): the committed files must equal the generated
//! text (the CI check), and real `analyze --json` / `compare --json`
//! outputs must validate against them; the sample logs' JSON messages must
//! validate against the hand-written MCAP message schemas they embed
//! (Python `jsonschema`, the interop venv at `ROTORDAQ_INTEROP_PYTHON`).
//!
//! Regenerate after changing a type: `UPDATE_SCHEMAS=1 cargo test --release
//! --test schemas`.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("schemas");
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// The first line where `a` and `b` differ: (1-based number, a's, b's).
fn first_difference(a: &str, b: &str) -> Option<(usize, String, String)> {
    let (mut la, mut lb) = (a.lines(), b.lines());
    for n in 1.. {
        match (la.next(), lb.next()) {
            (None, None) => return None,
            (x, y) if x == y => continue,
            (x, y) => {
                let show = |l: Option<&str>| l.map_or("<end of file>".to_string(), str::to_string);
                return Some((n, show(x), show(y)));
            }
        }
    }
    None
}

#[test]
fn first_difference_names_the_line() {
    assert_eq!(first_difference("a\nb\n", "a\nb\n"), None);
    assert_eq!(
        first_difference("a\nb\nc\n", "a\nx\nc\n"),
        Some((2, "b".into(), "x".into()))
    );
    assert_eq!(
        first_difference("a\n", "a\nb\n"),
        Some((2, "<end of file>".into(), "b".into()))
    );
}

/// Every generated schema equals its committed file in `schemas/`;
/// `UPDATE_SCHEMAS=1` rewrites the files instead.
#[test]
fn committed_schemas_match_the_types() {
    let update = std::env::var_os("UPDATE_SCHEMAS").is_some_and(|v| v == "1");
    let mut stale = Vec::new();
    for (name, text) in rotordaq::schemas::all() {
        let path = repo().join("schemas").join(name);
        if update {
            std::fs::write(&path, &text).unwrap();
            continue;
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        if let Some((n, old, new)) = first_difference(&committed, &text) {
            stale.push(format!(
                "schemas/{name} differs from the types at line {n}:\n  committed: {old}\n  generated: {new}"
            ));
        }
    }
    assert!(
        stale.is_empty(),
        "{}\nregenerate with: UPDATE_SCHEMAS=1 cargo test --release --test schemas",
        stale.join("\n")
    );
}

/// The generated schemas are JSON Schema 2020-12 documents with the
/// project's conventions: a `rotordaq.*` title, the format versions as
/// constants, non-finite numbers (written as null) allowed wherever a
/// number is, and each property described or named in `required`.
#[test]
fn generated_schemas_keep_titles_versions_and_nullable_numbers() {
    let all = rotordaq::schemas::all();
    let get = |n: &str| -> Value {
        let (_, t) = all.iter().find(|(f, _)| *f == n).unwrap();
        serde_json::from_str(t).unwrap()
    };
    let report = get("report.schema.json");
    let compare = get("compare.schema.json");
    for (s, title, key, version) in [
        (&report, "rotordaq.AnalyzeReport", "report_version", 1),
        (&compare, "rotordaq.Comparison", "compare_version", 2),
    ] {
        assert_eq!(s["$schema"], "https://json-schema.org/draft/2020-12/schema");
        assert_eq!(s["title"], title);
        assert!(s["description"].as_str().unwrap().contains("null"));
        assert_eq!(s["properties"][key]["const"], version);
        assert!(
            s["required"]
                .as_array()
                .unwrap()
                .contains(&Value::from(key))
        );
        // Every "number" also admits null.
        let mut numbers = 0;
        walk(s, &mut |v| {
            if let Some(t) = v.get("type") {
                let types: Vec<&str> = match t {
                    Value::String(x) => vec![x.as_str()],
                    Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
                    _ => vec![],
                };
                if types.contains(&"number") {
                    numbers += 1;
                    assert!(types.contains(&"null"), "{v}");
                }
            }
        });
        assert!(numbers > 20, "{title}: {numbers} numbers");
    }
    // The values the version constants describe are what the code writes.
    let r = &report["$defs"];
    assert!(r["Finding"]["properties"]["fault"]["enum"].is_array());
    assert_eq!(report["properties"]["speeds"]["$ref"], "#/$defs/SpeedsUsed");
}

fn walk(v: &Value, f: &mut impl FnMut(&Value)) {
    f(v);
    match v {
        Value::Object(o) => o.values().for_each(|x| walk(x, f)),
        Value::Array(a) => a.iter().for_each(|x| walk(x, f)),
        _ => {}
    }
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rotordaq"))
}

fn run(cmd: &mut Command) {
    let o = cmd.output().unwrap();
    assert!(
        o.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The Python at `ROTORDAQ_INTEROP_PYTHON`, or `None` (with a notice)
/// outside CI when it is unset.
fn interop_python(what: &str) -> Option<String> {
    match std::env::var("ROTORDAQ_INTEROP_PYTHON") {
        Ok(p) => Some(p),
        Err(_) if std::env::var_os("CI").is_some() => {
            panic!("CI: ROTORDAQ_INTEROP_PYTHON must point to the interop venv's python")
        }
        Err(_) => {
            eprintln!("ROTORDAQ_INTEROP_PYTHON not set: {what} is skipped outside CI");
            None
        }
    }
}

/// The hand-written MCAP message schemas (`schemas/keyphasor.json`,
/// `overall.json`, `truth_*.json`, as embedded in the sample logs) accept
/// the JSON messages of both sample logs (up to 500 per topic, evenly
/// spread; Python `jsonschema`, tests/interop/validate_json.py --mcap).
#[test]
fn sample_log_messages_validate_against_their_embedded_schemas() {
    let Some(py) = interop_python("the jsonschema validation of MCAP messages") else {
        return;
    };
    let o = Command::new(&py)
        .arg(repo().join("tests/interop/validate_json.py"))
        .arg("--mcap")
        .arg(repo().join("sample_logs/paper_case1_loose.mcap"))
        .arg(repo().join("sample_logs/paper_case1_normal.mcap"))
        .output()
        .unwrap_or_else(|e| panic!("{py}: {e}"));
    let out = String::from_utf8_lossy(&o.stdout);
    eprintln!("{out}{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "validate_json.py --mcap failed");
    for topic in [
        "/daq/Dev1/prox13x/overall",
        "/daq/keyphasor/inner",
        "/truth/impacts",
    ] {
        assert!(
            out.contains(&format!("paper_case1_loose.mcap {topic}: ")),
            "{topic} not checked: {out}"
        );
    }
}

/// `analyze --json` of both sample logs (one with `--baseline`, so the
/// baseline object is filled) and `compare --json` of the two validate
/// against the committed schemas with Python `jsonschema`
/// (tests/interop/validate_json.py). Skipped with a notice when
/// `ROTORDAQ_INTEROP_PYTHON` is unset outside CI.
#[test]
fn real_outputs_validate_against_the_schemas() {
    let Some(py) = interop_python("the jsonschema validation of real outputs") else {
        return;
    };
    let loose = repo().join("sample_logs/paper_case1_loose.mcap");
    let normal = repo().join("sample_logs/paper_case1_normal.mcap");
    let (ja, jb, jc) = (tmp("loose.json"), tmp("normal.json"), tmp("compare.json"));
    run(bin().arg("analyze").arg(&loose).arg("--json").arg(&ja));
    run(bin()
        .arg("analyze")
        .arg(&normal)
        .arg("--baseline")
        .arg(&loose)
        .arg("--json")
        .arg(&jb));
    run(bin()
        .arg("compare")
        .arg(&loose)
        .arg(&normal)
        .arg("--json")
        .arg(&jc));
    let b: Value = serde_json::from_str(&std::fs::read_to_string(&jb).unwrap()).unwrap();
    assert!(b["baseline"].is_object(), "--baseline fills `baseline`");
    let script = repo().join("tests/interop/validate_json.py");
    let schemas = repo().join("schemas");
    let o = Command::new(&py)
        .arg(&script)
        .arg(schemas.join("report.schema.json"))
        .arg(&ja)
        .arg(&jb)
        .arg("--")
        .arg(schemas.join("compare.schema.json"))
        .arg(&jc)
        .output()
        .unwrap_or_else(|e| panic!("{py}: {e}"));
    let out = String::from_utf8_lossy(&o.stdout);
    eprintln!("{out}{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "validate_json.py failed");
    assert_eq!(out.matches(": valid").count(), 3, "{out}");

    // The validator is not vacuous: a wrong version, a string for a count
    // and a missing required key are each reported, with a non-zero exit.
    let mut bad: Value = serde_json::from_str(&std::fs::read_to_string(&ja).unwrap()).unwrap();
    bad["report_version"] = Value::from(2);
    bad["channels"][0]["samples"] = Value::from("many");
    bad["speeds"].as_object_mut().unwrap().remove("note");
    let jbad = tmp("bad.json");
    std::fs::write(&jbad, bad.to_string()).unwrap();
    let o = Command::new(&py)
        .arg(&script)
        .arg(schemas.join("report.schema.json"))
        .arg(&jbad)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(!o.status.success(), "{out}");
    for at in ["$.report_version", "$.channels[0].samples", "$.speeds"] {
        assert!(out.contains(&format!("invalid at {at}:")), "{at}: {out}");
    }
}

/// The `--json` summaries of `simulate`, `import`, `dataset` and `demo`,
/// from real runs, validate against their generated schemas, and carry the
/// figures of what was written.
#[test]
fn command_summaries_validate_against_the_schemas() {
    let Some(py) = interop_python("the jsonschema validation of the command summaries") else {
        return;
    };
    let d = tmp("summaries");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let sim = d.join("sim.json");
    let mcap = d.join("sim.mcap");
    run(bin()
        .args(["simulate", "--duration", "0.1", "-o"])
        .arg(&mcap)
        .arg("--json")
        .arg(&sim));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&sim).unwrap()).unwrap();
    assert_eq!(
        v["record"]["bytes"],
        std::fs::metadata(&mcap).unwrap().len()
    );

    let csv = d.join("tone.csv");
    let mut text = String::from("t,acc\n");
    for k in 0..2048 {
        let t = k as f64 / 1024.0;
        text += &format!("{t},{}\n", (2.0 * std::f64::consts::PI * 30.0 * t).sin());
    }
    std::fs::write(&csv, text).unwrap();
    let imp = d.join("import.json");
    run(bin()
        .arg("import")
        .arg(&csv)
        .args(["--kind", "accelerometer", "-o"])
        .arg(d.join("tone.mcap"))
        .arg("--json")
        .arg(&imp));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&imp).unwrap()).unwrap();
    assert_eq!(v["channels"][0]["samples"], 2048);

    let sweep = d.join("sweep.toml");
    std::fs::write(
        &sweep,
        format!(
            "[sweep]\nname = \"s\"\nbase = \"{}\"\nseed = 3\nsamples = 1\n\n[set]\n\
             \"run.solver.duration\" = 0.1\n\"run.solver.run_in\" = 0.05\n\n[[axis]]\n\
             name = \"state\"\nkey = \"run.fault.state\"\nvalues = [\"loose\", \"normal\"]\n",
            repo().join("configs/paper_case1_loose.toml").display()
        ),
    )
    .unwrap();
    let ds = d.join("dataset.json");
    run(bin()
        .arg("dataset")
        .arg(&sweep)
        .arg("-o")
        .arg(d.join("ds"))
        .args(["--features", "--jobs", "1", "--json"])
        .arg(&ds));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&ds).unwrap()).unwrap();
    assert_eq!((v["total"].as_u64(), v["ran"].as_u64()), (Some(2), Some(2)));
    assert!(v["analyzer"].is_object(), "--features fills `analyzer`");

    let demo = d.join("demo.json");
    run(bin()
        .args(["demo", "--duration", "0.2", "--out-dir"])
        .arg(d.join("demo"))
        .arg("--json")
        .arg(&demo));

    let schemas = repo().join("schemas");
    let mut cmd = Command::new(&py);
    cmd.arg(repo().join("tests/interop/validate_json.py"));
    for (i, (schema, doc)) in [
        ("simulate", &sim),
        ("import", &imp),
        ("dataset", &ds),
        ("demo", &demo),
    ]
    .into_iter()
    .enumerate()
    {
        if i > 0 {
            cmd.arg("--");
        }
        cmd.arg(schemas.join(format!("{schema}.summary.schema.json")))
            .arg(doc);
    }
    let o = cmd.output().unwrap_or_else(|e| panic!("{py}: {e}"));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(out.matches(": valid").count(), 4, "{out}");
}
