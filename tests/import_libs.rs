//! Issue 18: the `.npz` reader (the `zip` crate for the archive, `npyz` for
//! the `.npy` headers) against archives NumPy and Python's zipfile wrote
//! (tests/fixtures/npz, made by make_npz_fixtures.py there), and the CSV
//! reader (the `csv` crate) on RFC 4180 quoting and CRLF line ends. Every
//! expected value is recomputed here from the formula that made the file.

use rotordaq::import::{Format, OpenOptions, open_source};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/npz")
        .join(name)
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotordaq-libs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every channel of `path`, read in chunks of 97 samples (so a channel
/// takes many `read_next` calls, as the import makes them).
fn read_all(path: &Path, format: Format) -> Vec<(String, Vec<f64>)> {
    let mut src = open_source(path, format, &OpenOptions::default()).unwrap();
    let names: Vec<String> = src.channels().iter().map(|c| c.name.clone()).collect();
    let mut out = Vec::new();
    for (i, n) in names.into_iter().enumerate() {
        let mut v = Vec::new();
        loop {
            let before = v.len();
            src.read_next(i, 97, &mut v).unwrap();
            if v.len() == before {
                break;
            }
        }
        out.push((n, v));
    }
    out
}

fn open_err(path: &Path, format: Format) -> String {
    match open_source(path, format, &OpenOptions::default()) {
        Ok(_) => panic!("{} opened", path.display()),
        Err(e) => e.to_string(),
    }
}

/// The arrays of make_npz_fixtures.py, one entry per channel.
fn expected() -> Vec<(String, Vec<f64>)> {
    let a: Vec<f64> = (0..1000).map(|k| k as f64 / 3.0 - 7.0).collect();
    let b: Vec<f64> = (0..1000i64)
        .map(|k| ((k * 37) % 65536 - 32768) as i16 as f64)
        .collect();
    let c = |j: u32| -> Vec<f64> {
        (0..400)
            .map(|r| (r as f32 / 3.0f32 + j as f32) as f64)
            .collect()
    };
    let d: Vec<f64> = (0..600i64).map(|k| (k * k - 300000) as f64).collect();
    let f = |j: u32| -> Vec<f64> { (0..300).map(|r| (r * 2 + j * 1000) as f64).collect() };
    vec![
        ("a".into(), a),
        ("b".into(), b),
        ("c[0]".into(), c(0)),
        ("c[1]".into(), c(1)),
        ("c[2]".into(), c(2)),
        ("d".into(), d),
        ("f[0]".into(), f(0)),
        ("f[1]".into(), f(1)),
    ]
}

fn assert_same(got: &[(String, Vec<f64>)], want: &[(String, Vec<f64>)]) {
    let names = |x: &[(String, Vec<f64>)]| x.iter().map(|c| c.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(got), names(want));
    for ((n, g), (_, w)) in got.iter().zip(want) {
        assert_eq!(g.len(), w.len(), "{n}");
        for (k, (x, y)) in g.iter().zip(w).enumerate() {
            assert_eq!(x.to_bits(), y.to_bits(), "{n}[{k}]: {x} vs {y}");
        }
    }
}

/// `np.savez` (stored members) and `np.savez_compressed` (deflated): every
/// dtype, C and Fortran order, big-endian, the 1-element member skipped.
#[test]
fn numpy_savez_and_savez_compressed_import_value_for_value() {
    for name in ["savez.npz", "savez_compressed.npz"] {
        let got = read_all(&fixture(name), Format::Npz);
        assert_same(&got, &expected());
    }
    let src = open_source(&fixture("savez.npz"), Format::Npz, &OpenOptions::default()).unwrap();
    let fmt = |n: &str| {
        src.channels()
            .iter()
            .find(|c| c.name == n)
            .and_then(|c| c.properties.get("sample_format").cloned())
    };
    assert_eq!(fmt("a").as_deref(), None.or(Some("f64le")));
    assert_eq!(fmt("b").as_deref(), Some("s16le"));
    assert_eq!(fmt("c[0]").as_deref(), Some("f32le"));
    assert_eq!(fmt("f[1]").as_deref(), Some("s32le"));
}

/// zip64 extra fields in the local headers and a zip64 end of central
/// directory (the classic record's fields 0xffff..): same values.
#[test]
fn zip64_npz_imports_value_for_value() {
    let raw = std::fs::read(fixture("zip64.npz")).unwrap();
    // The fixture really is zip64: the zip64 end record and its locator.
    assert!(raw.windows(4).any(|w| w == b"PK\x06\x06"));
    assert!(raw.windows(4).any(|w| w == b"PK\x06\x07"));
    let got = read_all(&fixture("zip64.npz"), Format::Npz);
    let want: Vec<_> = expected()
        .into_iter()
        .filter(|(n, _)| n == "a" || n.starts_with("c["))
        .collect();
    assert_same(&got, &want);
}

/// A plain `.npy` member taken out of the archive reads the same as in it.
#[test]
fn npy_member_alone_imports_the_same() {
    let raw = std::fs::read(fixture("savez.npz")).unwrap();
    // Stored member `d.npy` (big-endian int32): its bytes sit in the archive
    // as they are, from the magic on.
    let start = raw
        .windows(6)
        .enumerate()
        .filter(|(_, w)| *w == b"\x93NUMPY")
        .map(|(i, _)| i)
        .nth(3)
        .unwrap();
    let len = 2528; // d.npy: 128-byte header + 600 * 4
    let d = dir("npy");
    let p = d.join("d.npy");
    std::fs::write(&p, &raw[start..start + len]).unwrap();
    let got = read_all(&p, Format::Npy);
    let want: Vec<_> = expected().into_iter().filter(|(n, _)| n == "d").collect();
    assert_same(&got, &want);
}

/// Damaged archives: each error names the file, the member (or the zip
/// directory) and what was expected.
#[test]
fn npz_errors_name_file_member_and_expectation() {
    let d = dir("npz_err");
    let raw = std::fs::read(fixture("savez.npz")).unwrap();
    let put = |name: &str, bytes: &[u8]| {
        let p = d.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    // Cut: no end of central directory.
    let p = put("cut.npz", &raw[..raw.len() / 2]);
    let e = open_err(&p, Format::Npz);
    assert!(
        e.contains("cut.npz: zip directory: no end-of-central-directory record"),
        "{e}"
    );
    // A complex member (`<c8`, same header length).
    let mut z = raw.clone();
    let at = z.windows(14).position(|w| w == b"'descr': '<f8'").unwrap();
    z[at + 11] = b'c';
    let e = open_err(&put("complex.npz", &z), Format::Npz);
    assert!(
        e.contains("complex.npz: member `a.npy`: element type `<c8`, expected a real number type"),
        "{e}"
    );
    // A 3-D member.
    let mut z = raw.clone();
    let at = z.windows(7).position(|w| w == b"(1000,)").unwrap();
    z[at..at + 7].copy_from_slice(b"(1,1,1)");
    let e = open_err(&put("cube.npz", &z), Format::Npz);
    assert!(
        e.contains("cube.npz: member `a.npy`: shape [1, 1, 1]: expected a vector or a 2-D array"),
        "{e}"
    );
    // Not a .npy inside.
    let mut z = raw.clone();
    let at = z.windows(6).position(|w| w == b"\x93NUMPY").unwrap();
    z[at + 1] = b'X';
    let e = open_err(&put("magic.npz", &z), Format::Npz);
    assert!(
        e.contains("magic.npz: member `a.npy`: not a .npy array (expected the magic bytes"),
        "{e}"
    );
    // Method 12 (bzip2) in both headers of the first member.
    let mut z = raw.clone();
    let lh = z.windows(4).position(|w| w == b"PK\x03\x04").unwrap();
    z[lh + 8] = 12;
    let cd = z.windows(4).position(|w| w == b"PK\x01\x02").unwrap();
    z[cd + 10] = 12;
    let e = open_err(&put("bzip.npz", &z), Format::Npz);
    assert!(
        e.contains("bzip.npz: member `a.npy`: compression method") && e.contains("expected 0"),
        "{e}"
    );
    // The member's data cut off (its central directory kept).
    let first_cd = raw.windows(4).position(|w| w == b"PK\x01\x02").unwrap();
    let mut z = raw[..2000].to_vec();
    z.extend_from_slice(&raw[first_cd..]);
    let e = open_err(&put("short.npz", &z), Format::Npz);
    assert!(
        e.starts_with(&format!("{}", d.join("short.npz").display())),
        "{e}"
    );
    assert!(e.contains("truncated") || e.contains("damaged"), "{e}");
}

/// RFC 4180 quoting with CRLF line ends: names with the delimiter, doubled
/// quotes and a line break inside quotes; quoted numbers.
#[test]
fn csv_quoted_fields_and_crlf_import() {
    let d = dir("csv_q");
    let p = d.join("q.csv");
    let mut text = String::from(
        "# logger export\r\n\"time (s)\",\"acc \"\"DE\"\", x (m/s^2)\",plain,\"two\r\nlines, \"\"q\"\"\"\r\n",
    );
    let rows = 50;
    for k in 0..rows {
        text.push_str(&format!(
            "{:.3},\"{}\",{},\"{}e-3\"\r\n",
            k as f64 * 1e-3,
            k as f64 * 0.5 - 3.0,
            -(k as i64),
            k * 7
        ));
    }
    std::fs::write(&p, &text).unwrap();
    let src = open_source(&p, Format::Csv, &OpenOptions::default()).unwrap();
    let ch = src.channels();
    assert_eq!(
        ch.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(),
        ["acc \"DE\", x", "plain", "two\r\nlines, \"q\""]
    );
    assert_eq!(ch[0].unit.as_deref(), Some("m/s^2"));
    assert_eq!(ch[0].sample_rate_hz, Some(1000.0));
    let got = read_all(&p, Format::Csv);
    assert_eq!(
        got[0].1,
        (0..rows).map(|k| k as f64 * 0.5 - 3.0).collect::<Vec<_>>()
    );
    assert_eq!(got[1].1, (0..rows).map(|k| -(k as f64)).collect::<Vec<_>>());
    let want: Vec<f64> = (0..rows)
        .map(|k| format!("{}e-3", k * 7).parse().unwrap())
        .collect();
    assert_eq!(got[2].1, want);
}

/// European `;` with decimal commas, quoted cells (`"1,5"`), a quoted name
/// holding `;`, and trailing tabs in a tab-separated file.
#[test]
fn csv_semicolon_decimal_comma_and_trailing_tabs() {
    let d = dir("csv_eu");
    let p = d.join("eu.csv");
    let mut text = String::from("time (s);\"Kraft; links (N)\";Weg (mm)\n");
    for k in 0..30 {
        text.push_str(&format!(
            "{},{:03};\"{},5\";-{},25\n",
            k / 100,
            k % 100,
            k,
            k
        ));
    }
    std::fs::write(&p, &text).unwrap();
    let src = open_source(&p, Format::Csv, &OpenOptions::default()).unwrap();
    let ch = src.channels();
    assert_eq!(ch[0].name, "Kraft; links");
    assert_eq!(
        ch[0].properties.get("delimiter").map(String::as_str),
        Some(";")
    );
    assert_eq!(
        ch[0].properties.get("decimal").map(String::as_str),
        Some(",")
    );
    let got = read_all(&p, Format::Csv);
    assert_eq!(
        got[0].1,
        (0..30).map(|k| k as f64 + 0.5).collect::<Vec<_>>()
    );
    assert_eq!(
        got[1].1,
        (0..30).map(|k| -(k as f64) - 0.25).collect::<Vec<_>>()
    );
    // Tab-separated with a tab at the end of every line (header included).
    let p = d.join("tabs.txt");
    let mut text = String::from("t\ta\tb\t\r\n");
    for k in 0..20 {
        text.push_str(&format!("{}\t{}\t{}\t\r\n", k as f64 * 0.5, k, 2 * k));
    }
    std::fs::write(&p, &text).unwrap();
    let got = read_all(&p, Format::Csv);
    assert_eq!(got.len(), 2);
    assert_eq!(
        got[1].1,
        (0..20).map(|k| 2.0 * k as f64).collect::<Vec<_>>()
    );
}

/// Errors name the physical line, counting the lines inside a quoted
/// header name, and a quoted delimiter is one field, not two.
#[test]
fn csv_errors_name_the_physical_line() {
    let d = dir("csv_line");
    let p = d.join("l.csv");
    // Lines: 1 comment, 2-3 the header (a name with a line break), 4-8 data.
    let text = "# x\n\"t\",\"a\nb\",c\n0,1,2\n1,1,2\n2,\"1,5\",2\n3,1,2\n";
    std::fs::write(&p, text).unwrap();
    // The time column makes the reader parse the first rows at open.
    let e = open_err(&p, Format::Csv);
    assert!(
        e.contains("l.csv: line 6: column 2 (`a\nb`): `1,5` is not a number"),
        "{e}"
    );
    let p = d.join("n.csv");
    std::fs::write(&p, "t,a,b\n0,1,2\n1,1\n").unwrap();
    let e = open_err(&p, Format::Csv);
    assert!(
        e.contains("n.csv: line 3: 2 fields, expected 3 as in the header on line 1"),
        "{e}"
    );
    let p = d.join("open.csv");
    std::fs::write(&p, "t,\"a\n0,1\n1,2\n").unwrap();
    let e = open_err(&p, Format::Csv);
    assert!(
        e.contains("open.csv: line 1: the header ends inside a quoted name"),
        "{e}"
    );
}
