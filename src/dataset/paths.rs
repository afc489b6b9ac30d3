//! Key paths into the run and rig configs, e.g. `run.fault.gap`,
//! `rig.disks[0].unbalance`, `run.daq.devices[0].noise_v_rms`.
//!
//! Syntax: a root (`run` or `rig`), then `.key` segments (bare TOML keys:
//! letters, digits, `_`, `-`) and `[N]` array indices (0-based). Paths are
//! applied to the TOML value tree of the config with every default filled
//! in (the parsed config serialised back), so keys that were left out of the
//! file still exist; a missing last key (an optional setting that is off,
//! e.g. `run.fault.gap`) is inserted and then checked by the normal schema
//! and validation.

use std::fmt;

/// Which config a path addresses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Root {
    /// The run config (`[speeds]`, `[fault]`, `[solver]`, `[daq]`, ...).
    Run,
    /// The rig config (`[[disks]]`, `[[pedestals]]`, ...).
    Rig,
}

/// One step of a path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Seg {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// A parsed key path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KeyPath {
    /// The config addressed.
    pub root: Root,
    /// The steps below the root (at least one).
    pub segs: Vec<Seg>,
    text: String,
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

fn is_key_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '-'
}

impl KeyPath {
    /// Parses `run.a.b[2].c` or `rig.x[0]`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = |why: &str| {
            format!(
                "key path `{text}`: {why} (expected e.g. `run.fault.gap` or `rig.disks[0].unbalance`)"
            )
        };
        let (root, rest) = if let Some(r) = text.strip_prefix("run") {
            (Root::Run, r)
        } else if let Some(r) = text.strip_prefix("rig") {
            (Root::Rig, r)
        } else {
            return Err(bad("it must start with `run.` or `rig.`"));
        };
        let mut segs = Vec::new();
        let mut s = rest;
        while !s.is_empty() {
            if let Some(r) = s.strip_prefix('.') {
                let end = r.find(|c: char| !is_key_char(c)).unwrap_or(r.len());
                if end == 0 {
                    return Err(bad("empty key after `.`"));
                }
                segs.push(Seg::Key(r[..end].to_string()));
                s = &r[end..];
            } else if let Some(r) = s.strip_prefix('[') {
                let end = r.find(']').ok_or_else(|| bad("unclosed `[`"))?;
                let i: usize = r[..end]
                    .trim()
                    .parse()
                    .map_err(|_| bad(&format!("`[{}]` is not an array index", &r[..end])))?;
                if segs.is_empty() {
                    return Err(bad("an index needs a key before it"));
                }
                segs.push(Seg::Index(i));
                s = &r[end + 1..];
            } else {
                return Err(bad(&format!("unexpected `{s}`")));
            }
        }
        if segs.is_empty() {
            return Err(bad("no key below the root"));
        }
        Ok(Self {
            root,
            segs,
            text: text.to_string(),
        })
    }

    /// The path below the root as the config's own error messages spell
    /// it, e.g. `disks[0].unbalance`.
    pub fn config_key(&self) -> String {
        let mut out = String::new();
        for s in &self.segs {
            match s {
                Seg::Key(k) => {
                    if !out.is_empty() {
                        out.push('.');
                    }
                    out.push_str(k);
                }
                Seg::Index(i) => out.push_str(&format!("[{i}]")),
            }
        }
        out
    }

    /// Whether `other` is this path or lies below it (or the reverse).
    pub fn overlaps(&self, other: &KeyPath) -> bool {
        self.root == other.root && self.segs.iter().zip(&other.segs).all(|(a, b)| a == b)
    }

    /// Sets the value at this path in `tree` (the root's table).
    ///
    /// Missing table keys are created (the schema check that follows
    /// rejects unknown ones); indices must exist. A number keeps the type
    /// already there: an integral float replaces an integer as an integer,
    /// an integer replaces a float as a float.
    pub fn set(&self, tree: &mut toml::Value, value: toml::Value) -> Result<(), String> {
        let mut cur = tree;
        let mut here = match self.root {
            Root::Run => "run".to_string(),
            Root::Rig => "rig".to_string(),
        };
        let n = self.segs.len();
        for (k, seg) in self.segs.iter().enumerate() {
            let last = k + 1 == n;
            match seg {
                Seg::Key(key) => {
                    let kind = type_name(cur);
                    let toml::Value::Table(t) = cur else {
                        return Err(format!(
                            "`{here}` is {kind}, not a table, so it has no key `{key}`"
                        ));
                    };
                    if !t.contains_key(key) {
                        match self.segs.get(k + 1) {
                            Some(Seg::Index(_)) => {
                                return Err(format!(
                                    "`{here}` has no array `{key}` (keys: {})",
                                    keys_of(t)
                                ));
                            }
                            Some(Seg::Key(_)) => {
                                t.insert(key.clone(), toml::Value::Table(toml::Table::new()));
                            }
                            None => {
                                t.insert(key.clone(), value.clone());
                            }
                        }
                    }
                    here = format!("{here}.{key}");
                    let Some(next) = t.get_mut(key) else {
                        return Err(format!("`{here}` vanished"));
                    };
                    cur = next;
                }
                Seg::Index(i) => {
                    let kind = type_name(cur);
                    let toml::Value::Array(a) = cur else {
                        return Err(format!("`{here}` is {kind}, not an array"));
                    };
                    let len = a.len();
                    let Some(next) = a.get_mut(*i) else {
                        return Err(format!(
                            "`{here}` has {len} element{}, so index {i} is out of range",
                            if len == 1 { "" } else { "s" }
                        ));
                    };
                    here = format!("{here}[{i}]");
                    cur = next;
                }
            }
            if last {
                *cur = keep_number_type(cur, value);
                return Ok(());
            }
        }
        Ok(())
    }
}

fn keep_number_type(old: &toml::Value, new: toml::Value) -> toml::Value {
    match (old, &new) {
        (toml::Value::Integer(_), toml::Value::Float(x))
            if x.fract() == 0.0 && x.abs() < 9.0e15 =>
        {
            toml::Value::Integer(*x as i64)
        }
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
        _ => new,
    }
}

fn keys_of(t: &toml::Table) -> String {
    let v: Vec<&str> = t.keys().map(String::as_str).collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a datetime",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_sets() {
        let p = KeyPath::parse("rig.disks[1].unbalance").unwrap();
        assert_eq!(p.root, Root::Rig);
        assert_eq!(p.config_key(), "disks[1].unbalance");
        let mut t: toml::Value =
            toml::from_str("[[disks]]\nunbalance = 1.0\n[[disks]]\nunbalance = 2.0\n").unwrap();
        p.set(&mut t, toml::Value::Float(5e-3)).unwrap();
        assert_eq!(t["disks"][1]["unbalance"].as_float(), Some(5e-3));
        assert_eq!(t["disks"][0]["unbalance"].as_float(), Some(1.0));
        let e = KeyPath::parse("rig.disks[2].mass")
            .unwrap()
            .set(&mut t, toml::Value::Float(1.0))
            .unwrap_err();
        assert!(e.contains("has 2 elements, so index 2"), "{e}");
        assert!(KeyPath::parse("runx.a").is_err());
        assert!(KeyPath::parse("run").is_err());
        assert!(KeyPath::parse("run.a[x]").is_err());
        // integer stays integer, float stays float
        let mut t: toml::Value = toml::from_str("bits = 16\nrate = 1.0\n").unwrap();
        KeyPath::parse("run.bits")
            .unwrap()
            .set(&mut t, toml::Value::Float(12.0))
            .unwrap();
        KeyPath::parse("run.rate")
            .unwrap()
            .set(&mut t, toml::Value::Integer(3))
            .unwrap();
        assert_eq!(t["bits"].as_integer(), Some(12));
        assert_eq!(t["rate"].as_float(), Some(3.0));
    }
}
