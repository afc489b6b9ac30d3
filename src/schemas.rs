//! The JSON Schemas in `schemas/` that describe the JSON the CLI writes,
//! generated from the Rust types (schemars, draft 2020-12) so that they
//! cannot drift from what is serialised. `tests/schemas.rs` checks that the
//! committed files equal [`all`]; `UPDATE_SCHEMAS=1 cargo test --release
//! --test schemas` rewrites them.
//!
//! The MCAP message schemas embedded in recordings (`keyphasor.json`,
//! `overall.json`, ...) stay hand-written: their messages are built with
//! `serde_json::json!`, not from structs, and their text is part of every
//! recording's bytes.

use schemars::generate::SchemaSettings;
use schemars::transform::{RecursiveTransform, Transform};
use serde_json::Value;

/// Makes one schema (e.g. [`generate::<T>`](generate)).
type Make = fn() -> schemars::Schema;

/// The generated schemas: file name in `schemas/` and a function making
/// the schema. Add a `JsonSchema` type's file with one line here.
const ENTRIES: &[(&str, Make)] = &[
    ("report.schema.json", generate::<crate::report::Report>),
    (
        "compare.schema.json",
        generate::<crate::compare::Comparison>,
    ),
    (
        "simulate.summary.schema.json",
        generate::<crate::summary::SimulateSummary>,
    ),
    (
        "import.summary.schema.json",
        generate::<crate::summary::ImportJson>,
    ),
    (
        "dataset.summary.schema.json",
        generate::<crate::summary::DatasetJson>,
    ),
    (
        "dataset.baseline.schema.json",
        generate::<crate::dataset::baseline::BaselineJson>,
    ),
    (
        "demo.summary.schema.json",
        generate::<crate::summary::DemoJson>,
    ),
];

/// Each generated schema: its file name in `schemas/` and its text (pretty
/// JSON with a trailing newline), in [`ENTRIES`] order.
pub fn all() -> Vec<(&'static str, String)> {
    ENTRIES
        .iter()
        .map(|(name, make)| (*name, text(&make())))
        .collect()
}

/// Pretty JSON of a schema with a trailing newline (the committed form).
pub fn text(schema: &schemars::Schema) -> String {
    // A `Schema` is a JSON value; writing one cannot fail.
    let mut s = serde_json::to_string_pretty(schema).unwrap_or_default();
    s.push('\n');
    s
}

/// The schema of `T` as serialised (`Contract::Serialize`: every field
/// that is always written is required, `Option` is nullable), with the
/// project's conventions applied (see [`Conventions`]).
pub fn generate<T: schemars::JsonSchema>() -> schemars::Schema {
    SchemaSettings::draft2020_12()
        .for_serialize()
        .with_transform(RecursiveTransform(Conventions))
        .into_generator()
        .into_root_schema_for::<T>()
}

/// Applied to every subschema:
/// - `number` also admits `null`: serde_json writes a non-finite f64
///   (NaN, +-inf) as `null`, and the reports carry NaN for "not
///   measured" (docs/diagnosis.md);
/// - schemars' `format` on numbers and integers (`double`, `uint`, ...)
///   is dropped: not a JSON Schema format, and the width says nothing
///   to a reader of the JSON;
/// - descriptions read as text: single line breaks of doc comments are
///   joined (paragraph breaks kept) and rustdoc links lose their brackets.
#[derive(Clone, Copy, Debug)]
pub struct Conventions;

impl Transform for Conventions {
    fn transform(&mut self, schema: &mut schemars::Schema) {
        let Some(obj) = schema.as_object_mut() else {
            return;
        };
        let numeric = match obj.get_mut("type") {
            Some(Value::String(t)) if t == "number" => {
                obj.insert("type".into(), serde_json::json!(["number", "null"]));
                true
            }
            Some(Value::Array(types)) => {
                let has_number = types.iter().any(|t| t == "number");
                if has_number && !types.iter().any(|t| t == "null") {
                    types.push("null".into());
                }
                has_number || types.iter().any(|t| t == "integer")
            }
            Some(Value::String(t)) => t == "integer",
            _ => false,
        };
        if numeric {
            obj.remove("format");
        }
        if let Some(Value::String(d)) = obj.get_mut("description") {
            *d = clean_doc(d);
        }
    }
}

/// A doc comment as a description: single newlines joined with a space
/// (blank-line paragraph breaks and list items `- ...` kept), and the
/// brackets of rustdoc links around code spans removed.
fn clean_doc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for (i, para) in s.split("\n\n").enumerate() {
        if i > 0 {
            out.push_str("\n\n");
        }
        for (j, line) in para.lines().enumerate() {
            if j > 0 {
                out.push(if line.trim_start().starts_with("- ") {
                    '\n'
                } else {
                    ' '
                });
            }
            out.push_str(line.trim());
        }
    }
    out.replace("[`", "`").replace("`]", "`")
}

#[cfg(test)]
mod tests {
    use super::clean_doc;

    #[test]
    fn doc_lines_are_joined_paragraphs_kept_links_unbracketed() {
        assert_eq!(clean_doc("a b\nc\n\nd\n- e\n- f"), "a b c\n\nd\n- e\n- f");
        assert_eq!(clean_doc("see [`X::y`], [0, 1)"), "see `X::y`, [0, 1)");
    }
}
