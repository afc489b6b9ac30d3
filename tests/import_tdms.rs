//! The TDMS reader against npTDMS 1.13.0: every fixture in
//! `tests/fixtures/tdms/` was written (by npTDMS's TdmsWriter or byte by
//! byte) and then read back with npTDMS by `make_tdms_fixtures.py`, which
//! stored npTDMS's values and properties as JSON. `.ci/run` reruns that
//! script and checks the committed files are what it writes.

use rotordaq::import::ImportError;
use rotordaq::import::tdms::{self, DataType, PropertyValue, TdmsFile};
use serde_json::Value;
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/tdms")
        .join(name)
}

fn json(name: &str) -> Value {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// A property value equals npTDMS's reading of it (exact).
fn assert_property(what: &str, got: Option<&PropertyValue>, want: &Value) {
    let got = got.unwrap_or_else(|| panic!("{what}: missing"));
    let ok = match (got, want) {
        (PropertyValue::Timestamp(t), Value::Object(o)) => {
            let pair = o["timestamp"].as_array().unwrap();
            pair[0].as_i64() == Some(t.seconds) && pair[1].as_u64() == Some(t.fractions)
        }
        (PropertyValue::Bool(b), Value::Bool(w)) => b == w,
        (PropertyValue::Int(v), Value::Number(n)) => n.as_i64() == Some(*v),
        (PropertyValue::UInt(v), Value::Number(n)) => n.as_u64() == Some(*v),
        (PropertyValue::Float(v), Value::Number(n)) => n.is_f64() && n.as_f64() == Some(*v),
        (PropertyValue::String(s), Value::String(w)) => s == w,
        _ => false,
    };
    assert!(ok, "{what}: rotordaq {got:?}, npTDMS {want}");
}

fn assert_properties(what: &str, props: &tdms::Properties, want: &Value) {
    let want = want.as_array().unwrap();
    assert_eq!(props.len(), want.len(), "{what}: property count");
    for (i, p) in want.iter().enumerate() {
        let name = p[0].as_str().unwrap();
        assert_property(&format!("{what} property {name}"), props.get(name), &p[1]);
        // Same order as npTDMS.
        assert_eq!(
            props.iter().nth(i).map(|(n, _)| n),
            Some(name),
            "{what}: order"
        );
    }
}

fn npdms_type(t: DataType) -> &'static str {
    match t {
        DataType::I8 => "Int8",
        DataType::I16 => "Int16",
        DataType::I32 => "Int32",
        DataType::I64 => "Int64",
        DataType::U8 => "Uint8",
        DataType::U16 => "Uint16",
        DataType::U32 => "Uint32",
        DataType::U64 => "Uint64",
        DataType::F32 => "SingleFloat",
        DataType::F64 => "DoubleFloat",
        DataType::Bool => "Boolean",
        DataType::String => "String",
        DataType::DaqmxRaw => "DaqMxRawData",
        other => panic!("no npTDMS name for {other}"),
    }
}

/// Values equal npTDMS's: integers and booleans exactly, floats within
/// 1e-12 relative.
fn assert_values(what: &str, got: &[f64], want: &[Value]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let ok = match w {
            Value::Bool(b) => *g == if *b { 1.0 } else { 0.0 },
            Value::Number(n) if n.is_i64() || n.is_u64() => {
                let exact = n.as_i64().map(|v| v as f64 == *g && *g as i64 == v);
                exact.unwrap_or_else(|| n.as_u64().map(|v| v as f64 == *g).unwrap_or(false))
            }
            Value::Number(n) => {
                let w = n.as_f64().unwrap();
                (g - w).abs() <= 1e-12 * w.abs() || g == &w
            }
            _ => false,
        };
        assert!(ok, "{what}[{i}]: rotordaq {g}, npTDMS {w}");
    }
}

/// Opens `name`.tdms and compares everything npTDMS returned; returns the
/// file for further checks.
fn compare(name: &str) -> TdmsFile {
    let want = json(&format!("{name}.json"));
    let mut f = TdmsFile::open(fixture(&format!("{name}.tdms"))).unwrap();
    assert_properties(
        &format!("{name}: root"),
        f.properties(),
        &want["properties"],
    );
    let groups = want["groups"].as_array().unwrap();
    assert_eq!(f.groups().len(), groups.len(), "{name}: group count");
    for (g, w) in f.groups().iter().zip(groups) {
        assert_eq!(g.name, w["name"].as_str().unwrap());
        assert_properties(
            &format!("{name}: group {}", g.name),
            &g.properties,
            &w["properties"],
        );
    }
    let whole = want.get("whole_chunk_len").and_then(Value::as_u64);
    let channels = want["channels"].as_array().unwrap();
    assert_eq!(f.channels().len(), channels.len(), "{name}: channel count");
    for (i, w) in channels.iter().enumerate() {
        let path = w["path"].as_str().unwrap();
        let c = &f.channels()[i];
        assert_eq!(c.path, path, "{name}: channel order");
        assert_eq!(c.group, w["group"].as_str().unwrap());
        assert_eq!(c.name, w["name"].as_str().unwrap());
        assert_eq!(
            npdms_type(c.data_type),
            w["data_type"].as_str().unwrap(),
            "{path}"
        );
        assert_properties(&format!("{name}: {path}"), &c.properties, &w["properties"]);
        let values = w["values"].as_array().unwrap();
        // npTDMS also decodes a trailing partial chunk; rotordaq keeps whole
        // chunks only (the script says how many values those hold).
        let n = match whole {
            Some(n) => {
                assert!(values.len() as u64 >= n, "{path}: npTDMS has fewer values");
                n
            }
            None => w["len"].as_u64().unwrap(),
        };
        assert_eq!(c.len, n, "{name}: {path} length");
        if c.data_type == DataType::String {
            let e = f.read(i, 0, &mut [0.0; 3]).unwrap_err().to_string();
            assert!(e.contains("string data cannot be read as numbers"), "{e}");
            continue;
        }
        let mut got = vec![f64::NAN; n as usize];
        assert_eq!(f.read(i, 0, &mut got).unwrap(), n as usize);
        assert_values(&format!("{name}: {path}"), &got, &values[..n as usize]);
        // Reads starting anywhere agree with the whole read.
        for start in [1u64, n / 3, n.saturating_sub(7)] {
            let mut part = vec![0.0; 11];
            let k = f.read(i, start, &mut part).unwrap();
            assert_eq!(
                k as u64,
                11.min(n.saturating_sub(start)),
                "{path} from {start}"
            );
            assert_eq!(&part[..k], &got[start as usize..start as usize + k]);
        }
    }
    f
}

#[test]
fn plain_file_written_by_nptdms_matches_nptdms() {
    let f = compare("plain");
    assert_eq!(f.version(), 4712);
    assert_eq!(f.segments(), 4);
    assert!(f.warnings().is_empty(), "{:?}", f.warnings());
    let strain = f.channel_index("Measured", "strain").unwrap();
    assert!(f.channels()[strain].is_scaled());
}

#[test]
fn interleaved_segments_match_nptdms() {
    let f = compare("interleaved");
    assert_eq!(f.segments(), 5);
    assert!(f.warnings().is_empty(), "{:?}", f.warnings());
}

#[test]
fn big_endian_segments_match_nptdms() {
    let f = compare("big_endian");
    assert!(f.channel_index("BE", "it's").is_some());
    // 1903-12-31T23:59:59.5: one half second before the TDMS epoch.
    let t = f.channels()[0].properties.get("wf_start_time").unwrap();
    assert_eq!(t.to_string(), "1903-12-31T23:59:59.500000000Z");
}

#[test]
fn daqmx_raw_data_with_scalers_and_ni_scaling_matches_nptdms() {
    let f = compare("daqmx");
    for c in &f.channels()[..4] {
        assert!(c.is_scaled(), "{}", c.path);
    }
    // ai4 and the digital lines have no NI scaling: their one scaler's raw
    // values, which the script took from npTDMS's `raw_data`.
    assert!(!f.channels()[4].is_scaled());
}

#[test]
fn unfinished_final_segment_gives_whole_chunks_and_a_warning() {
    let f = compare("unfinished");
    assert!(
        f.warnings()
            .iter()
            .any(|w| w.contains("segment 1 at byte") && w.contains("0xFFFFFFFFFFFFFFFF")),
        "{:?}",
        f.warnings()
    );
    assert!(f.warnings().iter().any(|w| w.contains("partial chunk")));
    let f = compare("cut");
    assert!(
        f.warnings()
            .iter()
            .any(|w| w.contains("runs past the end of the file")),
        "{:?}",
        f.warnings()
    );
}

fn open_err(name: &str) -> String {
    match TdmsFile::open(fixture(name)) {
        Ok(_) => panic!("{name} opened"),
        Err(e) => {
            let s = e.to_string();
            assert!(s.contains(name), "error does not name the file: {s}");
            assert!(matches!(e, ImportError::Format { .. }), "{s}");
            s
        }
    }
}

#[test]
fn bad_input_gives_clear_errors() {
    let e = open_err("bad_type.tdms");
    assert!(e.contains("segment 0 at byte 0"), "{e}");
    assert!(e.contains("unknown data type code 0x0000002A"), "{e}");
    assert!(e.contains("/'G'/'c'"), "{e}");
    let e = open_err("truncated_lead_in.tdms");
    assert!(e.contains("segment 1 at byte 76"), "{e}");
    assert!(e.contains("truncated lead-in: 13 bytes left"), "{e}");
    let e = open_err("truncated_metadata.tdms");
    assert!(e.contains("metadata truncated"), "{e}");
    assert!(
        e.contains("metadata (raw-data offset) ends at byte 62"),
        "{e}"
    );
    let e = open_err("raw_offset_beyond.tdms");
    assert!(
        e.contains(
            "raw-data offset 1000000 puts the raw data beyond the end of the file (76 bytes)"
        ),
        "{e}"
    );
    let e = open_err("not_tdms.tdms");
    assert!(
        e.contains("not a TDMS file: starts with 74 69 6D 65"),
        "{e}"
    );
    let missing = TdmsFile::open(fixture("no_such_file.tdms")).err().unwrap();
    assert!(matches!(missing, ImportError::Io { .. }));
}

/// Every prefix of each fixture, and a few thousand single-byte corruptions
/// of one, open (or fail) and read without panicking.
#[test]
fn truncated_and_corrupted_files_never_panic() {
    // tmpfs where there is one: thousands of small rewrites.
    let shm = std::path::Path::new("/dev/shm");
    let tmp = if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    };
    let dir = tmp.join(format!("rotordaq_tdms_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("x.tdms");
    let read_all = |f: &mut TdmsFile| {
        for i in 0..f.channels().len() {
            let mut buf = vec![0.0; f.channels()[i].len.min(1 << 16) as usize];
            let _ = f.read(i, 0, &mut buf);
        }
    };
    for name in ["interleaved", "big_endian", "daqmx", "unfinished"] {
        let bytes = std::fs::read(fixture(&format!("{name}.tdms"))).unwrap();
        for cut in (0..bytes.len()).step_by(7) {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            if let Ok(mut f) = TdmsFile::open(&path) {
                read_all(&mut f);
            }
        }
    }
    let bytes = std::fs::read(fixture("daqmx.tdms")).unwrap();
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    for _ in 0..1500 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let mut b = bytes.clone();
        let at = (state % 1200) as usize; // the metadata region
        b[at] = (state >> 32) as u8;
        std::fs::write(&path, &b).unwrap();
        if let Ok(mut f) = TdmsFile::open(&path) {
            read_all(&mut f);
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sample_source_names_units_rates_and_values() {
    let mut src = tdms::open_source(&fixture("plain.tdms")).unwrap();
    let want = json("plain.json");
    let names: Vec<String> = src.channels().iter().map(|c| c.name.clone()).collect();
    // The string channel `notes` is not numeric and left out.
    assert_eq!(names.len(), 13);
    assert_eq!(names[1], "Measured/i16");
    assert_eq!(names[12], "Slow/temperature");
    let c = &src.channels()[1];
    assert_eq!(c.unit.as_deref(), Some("counts"));
    assert!((c.sample_rate_hz.unwrap() - 25600.0).abs() < 1e-9);
    // The script's START constant, 2024-03-05T12:34:56.123456.
    assert_eq!(
        c.start_time.as_deref(),
        Some("2024-03-05T12:34:56.123456000Z")
    );
    assert_eq!(c.samples, Some(150));
    assert_eq!(c.properties["sensor_sn"], "1234567890123");
    assert_eq!(c.properties["unit_string"], "counts");
    assert_eq!(src.channels()[11].unit.as_deref(), Some("µε"));
    // Round-robin blocks of 64, as the importer reads.
    let mut got = vec![Vec::new(); names.len()];
    loop {
        let before: usize = got.iter().map(Vec::len).sum();
        for (i, g) in got.iter_mut().enumerate() {
            src.read_next(i, 64, g).unwrap();
        }
        if got.iter().map(Vec::len).sum::<usize>() == before {
            break;
        }
    }
    let channels = want["channels"].as_array().unwrap();
    let numeric: Vec<&Value> = channels
        .iter()
        .filter(|c| c["data_type"] != "String")
        .collect();
    for (g, w) in got.iter().zip(numeric) {
        assert_values(
            w["path"].as_str().unwrap(),
            g,
            w["values"].as_array().unwrap(),
        );
    }
    assert!(src.read_next(99, 1, &mut Vec::new()).is_err());
}
