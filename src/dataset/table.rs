//! Columnar tables of a dataset (`manifest.parquet`, `features.parquet`):
//! Apache Parquet through the `parquet` crate's low-level writer, one row
//! group, no compression (the tables are small), every column nullable
//! except the run id.
//!
//! Column names are identifiers (`[A-Za-z_][A-Za-z0-9_]*`, see [`ident`]);
//! the file's key-value metadata (pyarrow: `schema.metadata`) maps each to
//! its unit (`rotordaq.units`, JSON object, `"1"` for a ratio, `""` where
//! none applies) and to the name the CSV uses (`rotordaq.sources`), and
//! gives the rotordaq that wrote it (`rotordaq.version`).

use parquet::basic::{LogicalType, Repetition, Type as Physical};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;
use std::path::Path;
use std::sync::Arc;

/// Values of one column (None: null).
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// UTF-8 strings.
    Str(Vec<Option<String>>),
    /// 64-bit floats.
    F64(Vec<Option<f64>>),
    /// 64-bit integers.
    I64(Vec<Option<i64>>),
    /// Booleans.
    Bool(Vec<Option<bool>>),
}

/// One column: its CSV name, unit and values.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    /// The name the CSV table uses (the Parquet name is [`ident`] of it).
    pub source: String,
    /// Unit (`m`, `s`, `rpm`, `1` for a ratio, empty where none applies).
    pub unit: String,
    /// The values, one per row.
    pub values: Values,
}

impl Column {
    /// A column named `source` (its CSV name) in `unit`.
    pub fn new(source: &str, unit: &str, values: Values) -> Self {
        Self {
            source: source.into(),
            unit: unit.into(),
            values,
        }
    }
}

/// The Parquet column name for a CSV name: `.` becomes `__`, `/` `_over_`,
/// `+` `_plus_`, `-` `_minus_`, any other character outside `[A-Za-z0-9_]`
/// `_`, and a leading digit gets a `c` before it:
/// `prox13x.1/2X1_ratio` -> `prox13x__1_over_2X1_ratio`,
/// `prox13x.X2-X1_ratio` -> `prox13x__X2_minus_X1_ratio`.
pub fn ident(name: &str) -> String {
    let mut s = String::with_capacity(name.len() + 8);
    for ch in name.chars() {
        match ch {
            'a'..='z' | 'A'..='Z' | '0'..='9' | '_' => s.push(ch),
            '.' => s.push_str("__"),
            '/' => s.push_str("_over_"),
            '+' => s.push_str("_plus_"),
            '-' => s.push_str("_minus_"),
            _ => s.push('_'),
        }
    }
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, 'c');
    }
    s
}

/// Writes `columns` (all of one length) to `path` atomically; `required`
/// names the one column that may hold no null (the run id).
pub fn write_parquet(path: &Path, columns: &[Column], required: &str) -> Result<(), String> {
    let bytes = parquet_bytes(columns, required).map_err(|e| format!("{}: {e}", path.display()))?;
    super::manifest::write_atomic(path, &bytes)
        .map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

fn parquet_bytes(columns: &[Column], required: &str) -> Result<Vec<u8>, String> {
    let err = |e: parquet::errors::ParquetError| e.to_string();
    let mut names: Vec<String> = Vec::with_capacity(columns.len());
    let mut fields = Vec::with_capacity(columns.len());
    for c in columns {
        let name = ident(&c.source);
        if names.contains(&name) {
            return Err(format!(
                "two columns map to the Parquet name `{name}` (one is `{}`)",
                c.source
            ));
        }
        let (physical, logical) = match c.values {
            Values::Str(_) => (Physical::BYTE_ARRAY, Some(LogicalType::String)),
            Values::F64(_) => (Physical::DOUBLE, None),
            Values::I64(_) => (Physical::INT64, None),
            Values::Bool(_) => (Physical::BOOLEAN, None),
        };
        let rep = if c.source == required {
            Repetition::REQUIRED
        } else {
            Repetition::OPTIONAL
        };
        let t = Type::primitive_type_builder(&name, physical)
            .with_repetition(rep)
            .with_logical_type(logical)
            .build()
            .map_err(err)?;
        fields.push(Arc::new(t));
        names.push(name);
    }
    let schema = Type::group_type_builder("rotordaq")
        .with_fields(fields)
        .build()
        .map_err(err)?;
    let units: serde_json::Map<String, serde_json::Value> = names
        .iter()
        .zip(columns)
        .map(|(n, c)| (n.clone(), c.unit.clone().into()))
        .collect();
    let sources: serde_json::Map<String, serde_json::Value> = names
        .iter()
        .zip(columns)
        .map(|(n, c)| (n.clone(), c.source.clone().into()))
        .collect();
    let meta = vec![
        KeyValue::new("rotordaq.version".into(), crate::version_long()),
        KeyValue::new(
            "rotordaq.units".into(),
            serde_json::Value::Object(units).to_string(),
        ),
        KeyValue::new(
            "rotordaq.sources".into(),
            serde_json::Value::Object(sources).to_string(),
        ),
    ];
    let props = WriterProperties::builder()
        .set_created_by(format!("rotordaq {} (parquet-rs)", crate::VERSION))
        .set_key_value_metadata(Some(meta))
        .build();
    let mut out = Vec::new();
    let mut w =
        SerializedFileWriter::new(&mut out, Arc::new(schema), Arc::new(props)).map_err(err)?;
    let mut rg = w.next_row_group().map_err(err)?;
    let mut k = 0;
    while let Some(mut col) = rg.next_column().map_err(err)? {
        let c = &columns[k];
        k += 1;
        let required = c.source == required;
        fn split<T: Clone>(v: &[Option<T>]) -> (Vec<T>, Vec<i16>) {
            let defs = v.iter().map(|x| i16::from(x.is_some())).collect();
            (v.iter().flatten().cloned().collect(), defs)
        }
        macro_rules! put {
            ($ty:ty, $vals:expr, $defs:expr) => {{
                let defs: Option<&[i16]> = if required { None } else { Some(&$defs) };
                col.typed::<$ty>()
                    .write_batch(&$vals, defs, None)
                    .map_err(err)?;
            }};
        }
        match &c.values {
            Values::Str(v) => {
                let (vals, defs) = split(v);
                let vals: Vec<ByteArray> = vals
                    .into_iter()
                    .map(|s| ByteArray::from(s.into_bytes()))
                    .collect();
                if required && defs.contains(&0) {
                    return Err(format!(
                        "column `{}`: a null in a required column",
                        c.source
                    ));
                }
                put!(ByteArrayType, vals, defs)
            }
            Values::F64(v) => {
                let (vals, defs) = split(v);
                put!(DoubleType, vals, defs)
            }
            Values::I64(v) => {
                let (vals, defs) = split(v);
                put!(Int64Type, vals, defs)
            }
            Values::Bool(v) => {
                let (vals, defs) = split(v);
                put!(BoolType, vals, defs)
            }
        }
        col.close().map_err(err)?;
    }
    rg.close().map_err(err)?;
    w.close().map_err(err)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_become_identifiers() {
        for (a, b) in [
            ("prox13x.1/2X1_ratio", "prox13x__1_over_2X1_ratio"),
            ("prox13x.X2-X1_ratio", "prox13x__X2_minus_X1_ratio"),
            (
                "acc_ped_y.X1+X2_over_floor",
                "acc_ped_y__X1_plus_X2_over_floor",
            ),
            ("param.gap_m", "param__gap_m"),
            ("1X", "c1X"),
            ("a b", "a_b"),
        ] {
            assert_eq!(ident(a), b);
        }
        for a in ["prox13x.1/2X1_ratio", "x y", "9", "orbit.node_13.ratio"] {
            let s = ident(a);
            let mut ch = s.chars();
            assert!(
                ch.next()
                    .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            );
            assert!(ch.all(|c| c.is_ascii_alphanumeric() || c == '_'), "{s}");
        }
    }

    #[test]
    fn a_table_is_a_parquet_file() {
        let cols = vec![
            Column {
                source: "run_id".into(),
                unit: String::new(),
                values: Values::Str(vec![Some("a".into()), Some("b".into())]),
            },
            Column {
                source: "x.1/2X".into(),
                unit: "1".into(),
                values: Values::F64(vec![Some(0.5), None]),
            },
        ];
        let b = parquet_bytes(&cols, "run_id").unwrap();
        // magic at both ends (Parquet format: "PAR1")
        assert_eq!(&b[..4], b"PAR1");
        assert_eq!(&b[b.len() - 4..], b"PAR1");
        // deterministic
        assert_eq!(b, parquet_bytes(&cols, "run_id").unwrap());
        // a clash of names is refused
        let mut two = cols.clone();
        two[1].source = "run.id".into();
        two.push(Column {
            source: "run__id".into(),
            unit: String::new(),
            values: Values::I64(vec![Some(1), Some(2)]),
        });
        assert!(
            parquet_bytes(&two, "run_id")
                .unwrap_err()
                .contains("run__id")
        );
    }
}
