//! The config files compiled into the binary, found by name.
//!
//! A `--config NAME` that is no file on disk may name one of these (with or
//! without `.toml`, as `<embedded>/NAME` or as `configs/NAME`), so that a
//! user without a checkout can run every shipped config; a file on disk of
//! that name always wins. Embedded files sit at their path below `configs/`
//! (`sweeps/reference_200.toml`), so that the relative names inside them (a
//! run's `rig`, a sweep's `base`) resolve among them as they do on disk.

use super::ConfigError;
use std::path::{Component, Path, PathBuf};

/// The path prefix of an embedded config, e.g. `<embedded>/reference_rig.toml`.
pub const PREFIX: &str = "<embedded>";

/// What a config file is, i.e. which option takes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A run (`simulate`, `modes`, `campbell`, `unbalance-response --config`).
    Run,
    /// A rig, named by a run's `rig` key.
    Rig,
    /// A sweep (`dataset SWEEP`).
    Sweep,
    /// Analyzer thresholds (`analyze`, `compare --config`).
    Diagnosis,
}

impl Kind {
    /// The word used in listings and errors.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Run => "run",
            Kind::Rig => "rig",
            Kind::Sweep => "sweep",
            Kind::Diagnosis => "diagnosis",
        }
    }
}

/// One embedded config file.
#[derive(Debug)]
pub struct Embedded {
    /// Its path below `configs/`, e.g. `paper_case1_loose.toml`.
    pub name: &'static str,
    /// What it configures.
    pub kind: Kind,
    /// The file's text, byte for byte.
    pub text: &'static str,
}

macro_rules! embed {
    ($name:literal, $kind:ident) => {
        Embedded {
            name: $name,
            kind: Kind::$kind,
            text: include_str!(concat!("../../configs/", $name)),
        }
    };
}

/// Every config compiled into the binary, in listing order.
pub const EMBEDDED: &[Embedded] = &[
    embed!("paper_case1_loose.toml", Run),
    embed!("paper_case1_normal.toml", Run),
    embed!("paper_case2_loose.toml", Run),
    embed!("paper_case2_normal.toml", Run),
    embed!("paper_case1_runup.toml", Run),
    embed!("paper_case1_runup_normal.toml", Run),
    embed!("reference_rig.toml", Rig),
    embed!("reference_rig_sfd.toml", Rig),
    embed!("sweeps/reference_200.toml", Sweep),
    embed!("sweeps/benchmark_nuisance.toml", Sweep),
    Embedded {
        name: "diagnosis.toml",
        kind: Kind::Diagnosis,
        text: crate::diagnosis::DEFAULT_CONFIG,
    },
];

impl Embedded {
    /// `<embedded>/NAME`, the path its `Source` and errors show.
    pub fn path(&self) -> PathBuf {
        PathBuf::from(format!("{PREFIX}/{}", self.name))
    }

    /// The first sentence of the file's leading comment, without
    /// parenthesised file references, at most `max` characters (cut at a
    /// word, with `...`).
    pub fn description(&self, max: usize) -> String {
        let mut text = String::new();
        for line in self.text.lines() {
            let Some(c) = line.trim_start().strip_prefix('#') else {
                break;
            };
            let c = c.trim();
            if c.is_empty() {
                break;
            }
            if !text.is_empty() {
                text.push(' ');
            }
            text.push_str(c);
        }
        let end = [". ", ": "]
            .iter()
            .filter_map(|p| text.find(p))
            .min()
            .unwrap_or(text.len());
        let first = drop_file_refs(text[..end].trim_end_matches('.'));
        let first = first.as_str();
        if first.chars().count() <= max {
            return first.to_string();
        }
        let mut cut = String::new();
        for w in first.split(' ') {
            if cut.chars().count() + w.chars().count() + 4 > max {
                break;
            }
            if !cut.is_empty() {
                cut.push(' ');
            }
            cut.push_str(w);
        }
        format!("{}...", cut.trim_end_matches(','))
    }

    /// The embedded files this one names, transitively: a run's rig, a
    /// sweep's base run and that run's rig.
    pub fn requires(&self) -> Vec<&'static Embedded> {
        let Ok(t) = self.text.parse::<toml::Table>() else {
            return Vec::new();
        };
        let rel = match self.kind {
            Kind::Run => t.get("rig").and_then(|v| v.as_str()),
            Kind::Sweep => t
                .get("sweep")
                .and_then(|s| s.get("base"))
                .and_then(|v| v.as_str()),
            Kind::Rig | Kind::Diagnosis => None,
        };
        let path = self.path();
        let dir = path.parent().unwrap_or(Path::new(PREFIX));
        let Some(dep) = rel.and_then(|r| at(&dir.join(r))) else {
            return Vec::new();
        };
        let mut out = vec![dep];
        out.extend(dep.requires());
        out
    }
}

/// `text` without ` (...)` groups that name files (a word with a `/` and a
/// letter, or ending in `.md`, `.rs`, `.toml`), which a one-line
/// description has no room for.
fn drop_file_refs(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(open) = rest.find(" (") {
        let Some(len) = rest[open..].find(')') else {
            break;
        };
        let inner = &rest[open + 2..open + len];
        let is_ref = inner.split_whitespace().any(|w| {
            let w = w.trim_end_matches([',', ';']);
            (w.contains('/') && w.contains(char::is_alphabetic))
                || [".md", ".rs", ".toml"].iter().any(|x| w.ends_with(x))
        });
        out.push_str(&rest[..open]);
        if !is_ref {
            out.push_str(&rest[open..=open + len]);
        }
        rest = &rest[open + len + 1..];
    }
    out.push_str(rest);
    out
}

/// The embedded config at `path` (`<embedded>/NAME`, `.` and `..` taken
/// lexically), if there is one.
pub fn at(path: &Path) -> Option<&'static Embedded> {
    let mut parts: Vec<String> = Vec::new();
    let mut comps = path.components();
    if comps.next()?.as_os_str() != PREFIX {
        return None;
    }
    for c in comps {
        match c {
            Component::Normal(s) => parts.push(s.to_string_lossy().into_owned()),
            Component::ParentDir => {
                parts.pop()?;
            }
            Component::CurDir => {}
            _ => return None,
        }
    }
    let name = parts.join("/");
    EMBEDDED.iter().find(|e| e.name == name)
}

/// Whether `path` is below `<embedded>`.
pub fn is_embedded_path(path: &Path) -> bool {
    path.components()
        .next()
        .is_some_and(|c| c.as_os_str() == PREFIX)
}

/// The embedded config called `name`: its name below `configs/` with or
/// without `.toml`, the same after `<embedded>/` or `configs/`, or its file
/// name alone when no other embedded file has it (`reference_200`).
pub fn find(name: &str) -> Option<&'static Embedded> {
    let n = name.replace('\\', "/");
    let n = n.trim_start_matches("./");
    let n = n
        .strip_prefix(&format!("{PREFIX}/"))
        .or_else(|| n.strip_prefix("configs/"))
        .unwrap_or(n);
    let with_ext = if n.ends_with(".toml") {
        n.to_string()
    } else {
        format!("{n}.toml")
    };
    if let Some(e) = EMBEDDED.iter().find(|e| e.name == with_ext) {
        return Some(e);
    }
    if with_ext.contains('/') {
        return None;
    }
    let mut by_file = EMBEDDED
        .iter()
        .filter(|e| e.name.rsplit('/').next() == Some(with_ext.as_str()));
    match (by_file.next(), by_file.next()) {
        (Some(e), None) => Some(e),
        _ => None,
    }
}

/// The names of the embedded configs of `kind` (all with `None`).
pub fn names(kind: Option<Kind>) -> Vec<&'static str> {
    EMBEDDED
        .iter()
        .filter(|e| kind.is_none_or(|k| e.kind == k))
        .map(|e| e.name)
        .collect()
}

/// Where a `--config` argument was found.
#[derive(Debug)]
pub enum Resolved {
    /// A file on disk of that name (always preferred).
    File(PathBuf),
    /// No such file: the embedded config of that name.
    Embedded(&'static Embedded),
}

impl Resolved {
    /// The path to load: the file, or `<embedded>/NAME`.
    pub fn path(&self) -> PathBuf {
        match self {
            Resolved::File(p) => p.clone(),
            Resolved::Embedded(e) => e.path(),
        }
    }

    /// The text, read from disk or embedded.
    pub fn text(&self) -> Result<String, ConfigError> {
        match self {
            Resolved::File(p) => std::fs::read_to_string(p).map_err(|source| ConfigError::Io {
                file: p.clone(),
                source,
            }),
            Resolved::Embedded(e) => Ok(e.text.to_string()),
        }
    }

    /// For stderr, when an embedded config was taken: which one and why,
    /// e.g. `config: embedded paper_case1_normal.toml (no file of that name
    /// here)`. `arg` is what was given.
    pub fn note(&self, arg: &Path) -> Option<String> {
        let Resolved::Embedded(e) = self else {
            return None;
        };
        Some(if is_embedded_path(arg) {
            format!("config: embedded {}", e.name)
        } else if arg == Path::new(e.name) {
            format!("config: embedded {} (no file of that name here)", e.name)
        } else {
            format!(
                "config: embedded {} (no file {} here)",
                e.name,
                arg.display()
            )
        })
    }
}

/// Finds the `kind` config `arg` names: the file when anything exists at
/// that path, else an embedded config (see [`find`]). Neither: an error
/// saying the file cannot be read and listing the embedded configs of
/// `kind`.
pub fn resolve(arg: &Path, kind: Kind) -> Result<Resolved, ConfigError> {
    let on_disk = std::fs::symlink_metadata(arg);
    if on_disk.is_ok() && !is_embedded_path(arg) {
        return Ok(Resolved::File(arg.to_path_buf()));
    }
    let found = find(&arg.to_string_lossy());
    match found {
        Some(e) if e.kind == kind => Ok(Resolved::Embedded(e)),
        _ => Err(ConfigError::NotFound {
            file: arg.to_path_buf(),
            source: match on_disk {
                Err(e) => e,
                Ok(_) => {
                    std::io::Error::new(std::io::ErrorKind::NotFound, "no such embedded config")
                }
            },
            kind: kind.name(),
            other: found.map(|e| (e.name, e.kind.name())),
            names: names(Some(kind)),
        }),
    }
}

/// Writes the embedded config `name` and the files it requires (a run's
/// rig; a sweep's base run and rig) below `dir` at their paths below
/// `configs/`, so that it loads from there as a normal file. Creates `dir`;
/// refuses, before writing anything, to replace an existing file unless
/// `force`. Returns the paths written.
pub fn copy(name: &str, dir: &Path, force: bool) -> Result<Vec<PathBuf>, String> {
    let e = find(name).ok_or_else(|| unknown(name))?;
    if std::fs::metadata(dir).is_ok_and(|m| !m.is_dir()) {
        return Err(format!(
            "{}: exists and is not a directory (nothing written)",
            dir.display()
        ));
    }
    let mut files = vec![e];
    files.extend(e.requires());
    let targets: Vec<(PathBuf, &Embedded)> = files.iter().map(|f| (dir.join(f.name), *f)).collect();
    if !force {
        let there: Vec<String> = targets
            .iter()
            .filter(|(p, _)| std::fs::symlink_metadata(p).is_ok())
            .map(|(p, _)| p.display().to_string())
            .collect();
        if !there.is_empty() {
            return Err(format!(
                "{} already exist{}; not overwritten (nothing written; --force replaces {})",
                there.join(", "),
                if there.len() == 1 { "s" } else { "" },
                if there.len() == 1 { "it" } else { "them" },
            ));
        }
    }
    let mut written = Vec::new();
    for (p, f) in &targets {
        if let Some(d) = p.parent() {
            std::fs::create_dir_all(d)
                .map_err(|err| crate::fsutil::io_error(d, "cannot create the directory", &err))?;
        }
        let res = if force {
            std::fs::write(p, f.text)
        } else {
            use std::io::Write;
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(p)
                .and_then(|mut file| file.write_all(f.text.as_bytes()))
        };
        res.map_err(|err| crate::fsutil::io_error(p, "cannot write", &err))?;
        written.push(p.clone());
    }
    Ok(written)
}

/// The error for an unknown embedded name, listing the valid ones.
pub fn unknown(name: &str) -> String {
    format!(
        "no embedded config `{name}`; embedded configs: {} (see `rotordaq configs list`)",
        names(None).join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_in_every_form() {
        for n in [
            "paper_case1_normal.toml",
            "paper_case1_normal",
            "<embedded>/paper_case1_normal.toml",
            "configs/paper_case1_normal.toml",
            "./paper_case1_normal.toml",
        ] {
            assert_eq!(
                find(n).map(|e| e.name),
                Some("paper_case1_normal.toml"),
                "{n}"
            );
        }
        assert_eq!(
            find("reference_200").map(|e| e.name),
            Some("sweeps/reference_200.toml")
        );
        assert_eq!(
            find("sweeps/reference_200").map(|e| e.name),
            Some("sweeps/reference_200.toml")
        );
        for n in ["nope", "other/paper_case1_normal.toml", "", "<embedded>/"] {
            assert!(find(n).is_none(), "{n}");
        }
    }

    #[test]
    fn embedded_paths_normalise_lexically() {
        let at_ = |p: &str| at(Path::new(p)).map(|e| e.name);
        assert_eq!(
            at_("<embedded>/sweeps/../paper_case1_loose.toml"),
            Some("paper_case1_loose.toml")
        );
        assert_eq!(
            at_("<embedded>/./reference_rig.toml"),
            Some("reference_rig.toml")
        );
        assert_eq!(at_("<embedded>/../reference_rig.toml"), None);
        assert_eq!(at_("reference_rig.toml"), None);
    }

    #[test]
    fn requirements_follow_rig_and_base() {
        let req = |n: &str| -> Vec<&str> {
            find(n)
                .map(|e| e.requires().iter().map(|r| r.name).collect())
                .unwrap_or_default()
        };
        assert_eq!(req("paper_case1_runup"), ["reference_rig_sfd.toml"]);
        assert_eq!(
            req("reference_200"),
            ["paper_case1_loose.toml", "reference_rig.toml"]
        );
        assert!(req("reference_rig").is_empty());
    }

    #[test]
    fn descriptions_are_first_sentences_without_file_references() {
        let e = |text: &'static str| Embedded {
            name: "x.toml",
            kind: Kind::Run,
            text,
        };
        assert_eq!(
            e("# A rig (../shared/x.md), SI units. More.\n# b\nk = 1\n").description(80),
            "A rig, SI units"
        );
        assert_eq!(
            e("# Case (4200 / 5400 rpm): then\n").description(80),
            "Case (4200 / 5400 rpm)"
        );
        assert_eq!(e("# one two three four\n").description(14), "one two...");
        assert_eq!(e("k = 1\n").description(10), "");
    }
}
