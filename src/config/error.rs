//! Configuration errors that name the file, the key (with its line) and what
//! was expected.

use std::fmt;
use std::path::PathBuf;

/// An error in a rig or run configuration.
#[derive(Debug)]
pub enum ConfigError {
    /// The file could not be read.
    Io {
        /// File that failed.
        file: PathBuf,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// The TOML did not parse or did not match the schema (unknown key,
    /// wrong type, missing key).
    Parse {
        /// File being parsed.
        file: PathBuf,
        /// 1-based line, when the parser gave a position.
        line: Option<usize>,
        /// The parser's message.
        message: String,
    },
    /// A value parsed but is not acceptable.
    Invalid {
        /// File holding the value.
        file: PathBuf,
        /// Dotted key path, e.g. `disks[2].mass`.
        key: String,
        /// 1-based line of the key, when it could be located.
        line: Option<usize>,
        /// What was expected instead.
        expected: String,
    },
    /// A value given on the command line (overriding a key of the file) is
    /// not acceptable.
    Override {
        /// The flag, e.g. `--run-in`.
        flag: String,
        /// Dotted key path it overrides, e.g. `solver.run_in`.
        key: String,
        /// The config file whose key it overrides.
        file: PathBuf,
        /// What was expected instead.
        expected: String,
    },
    /// A `--config` argument that is neither a file nor an embedded config
    /// of the kind wanted.
    NotFound {
        /// What was given.
        file: PathBuf,
        /// Why the file could not be read.
        source: std::io::Error,
        /// The kind wanted, e.g. `run`.
        kind: &'static str,
        /// (name, kind) of the embedded config of that name when it is of
        /// another kind.
        other: Option<(&'static str, &'static str)>,
        /// The embedded configs of the kind wanted.
        names: Vec<&'static str>,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Io { file, source } => {
                write!(f, "{}: cannot read: {source}", file.display())
            }
            ConfigError::Parse {
                file,
                line,
                message,
            } => {
                write!(f, "{}", file.display())?;
                if let Some(l) = line {
                    write!(f, ":{l}")?;
                }
                write!(f, ": {}", message.trim_end())
            }
            ConfigError::Invalid {
                file,
                key,
                line,
                expected,
            } => {
                write!(f, "{}", file.display())?;
                if let Some(l) = line {
                    write!(f, ":{l}")?;
                }
                write!(f, ": key `{key}`: {expected}")
            }
            ConfigError::Override {
                flag,
                key,
                file,
                expected,
            } => write!(
                f,
                "{flag}: key `{key}` (command-line override of {}): {expected}",
                file.display()
            ),
            ConfigError::NotFound {
                file,
                source,
                kind,
                other,
                names,
            } => {
                write!(f, "{}: cannot read: {source}, ", file.display())?;
                match other {
                    Some((name, k)) => write!(
                        f,
                        "and the embedded {name} is a {k} config, not a {kind} config"
                    )?,
                    None => write!(f, "and no embedded {kind} config has that name")?,
                }
                write!(
                    f,
                    "; embedded {kind} configs (`rotordaq configs list`): {}",
                    names.join(", ")
                )
            }
        }
    }
}

impl std::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ConfigError::Io { source, .. } | ConfigError::NotFound { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// 1-based line of byte offset `pos` in `text`.
pub(crate) fn line_of(text: &str, pos: usize) -> usize {
    text.as_bytes()[..pos.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Finds the line of a dotted key path such as `disks[2].mass` in a TOML
/// document, falling back to the deepest part of the path that exists.
pub(crate) fn locate_key(text: &str, key: &str) -> Option<usize> {
    use toml::de::{DeTable, DeValue};
    let doc = DeTable::parse(text).ok()?;
    let mut best = None;
    let mut table: Option<&DeTable> = Some(doc.get_ref());
    let mut value: Option<&toml::Spanned<DeValue>> = None;
    for seg in split_key(key) {
        match seg {
            Seg::Key(k) => {
                let t = match (table, value) {
                    (Some(t), None) => t,
                    (_, Some(v)) => match v.get_ref() {
                        DeValue::Table(t) => t,
                        _ => return best,
                    },
                    _ => return best,
                };
                let (_, v) = t.iter().find(|(name, _)| name.get_ref().as_ref() == k)?;
                best = Some(line_of(text, v.span().start));
                value = Some(v);
                table = None;
            }
            Seg::Index(i) => {
                let v = value?;
                match v.get_ref() {
                    DeValue::Array(a) => {
                        let item = a.get(i)?;
                        best = Some(line_of(text, item.span().start));
                        value = Some(item);
                    }
                    _ => return best,
                }
            }
        }
    }
    best
}

/// Dotted key path (e.g. `disks[2].mass`) of the deepest key or value whose
/// span holds byte offset `pos`, for parser errors that give a position but
/// not the key (wrong types, missing fields).
pub(crate) fn key_at(text: &str, pos: usize) -> Option<String> {
    use toml::de::{DeTable, DeValue};
    fn holds(span: std::ops::Range<usize>, pos: usize) -> bool {
        span.start <= pos && pos < span.end.max(span.start + 1)
    }
    fn value(v: &toml::Spanned<DeValue>, pos: usize, path: String, best: &mut Option<String>) {
        if holds(v.span(), pos) && best.as_ref().is_none_or(|b| b.len() < path.len()) {
            *best = Some(path.clone());
        }
        match v.get_ref() {
            DeValue::Table(t) => table(t, pos, &path, best),
            DeValue::Array(a) => {
                for (i, item) in a.iter().enumerate() {
                    value(item, pos, format!("{path}[{i}]"), best);
                }
            }
            _ => {}
        }
    }
    fn table(t: &DeTable, pos: usize, prefix: &str, best: &mut Option<String>) {
        for (k, v) in t.iter() {
            let name: &str = k.get_ref().as_ref();
            let path = if prefix.is_empty() {
                name.to_string()
            } else {
                format!("{prefix}.{name}")
            };
            if holds(k.span(), pos) && best.as_ref().is_none_or(|b| b.len() < path.len()) {
                *best = Some(path.clone());
            }
            value(v, pos, path, best);
        }
    }
    let doc = DeTable::parse(text).ok()?;
    let mut best = None;
    table(doc.get_ref(), pos, "", &mut best);
    best
}

enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

fn split_key(key: &str) -> Vec<Seg<'_>> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let mut rest = part;
        if let Some(b) = rest.find('[') {
            if b > 0 {
                out.push(Seg::Key(&rest[..b]));
            }
            rest = &rest[b..];
            while let Some(stripped) = rest.strip_prefix('[') {
                let Some(e) = stripped.find(']') else { break };
                if let Ok(i) = stripped[..e].parse() {
                    out.push(Seg::Index(i));
                }
                rest = &stripped[e + 1..];
            }
        } else if !rest.is_empty() {
            out.push(Seg::Key(rest));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locates_nested_keys() {
        let doc = "a = 1\n[[disks]]\nmass = 1\n[[disks]]\nname = \"x\"\nmass = -2\n";
        assert_eq!(locate_key(doc, "a"), Some(1));
        assert_eq!(locate_key(doc, "disks[1].mass"), Some(6));
        assert_eq!(locate_key(doc, "disks[0].mass"), Some(3));
    }

    #[test]
    fn finds_the_key_at_a_position() {
        let doc = "a = 1\n[solver]\ndt = \"x\"\n[[disks]]\nmass = 1\n[[disks]]\nmass = \"y\"\n";
        let at = |needle: &str| key_at(doc, doc.find(needle).unwrap());
        assert_eq!(at("\"x\"").as_deref(), Some("solver.dt"));
        assert_eq!(at("\"y\"").as_deref(), Some("disks[1].mass"));
        assert_eq!(at("1\n[solver]").as_deref(), Some("a"));
    }
}
