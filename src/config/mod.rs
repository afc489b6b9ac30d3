//! TOML configuration: rig and run files, parsed with serde and validated.
//!
//! Unknown keys are errors. Every error names the file, the key (with its
//! line where it can be located) and what was expected. The reference rig and
//! the paper's run configs are embedded in the binary so that `simulate` needs
//! no file at all.

pub mod embedded;
mod error;
mod rig;
mod run;
pub mod timestamp;
mod validate;

pub use embedded::{EMBEDDED, Embedded, Kind, Resolved, resolve};
pub use error::ConfigError;
pub use rig::*;
pub use run::*;
pub use validate::{BearingTarget, RUB_OMEGA_DT_MAX, parse_target, rub_disk};

use std::path::{Path, PathBuf};

/// The run used when no config is given: the paper's case 1, loose.
pub const DEFAULT_RUN: &str = "paper_case1_loose.toml";

/// Text of a config and where it came from.
#[derive(Clone, Debug, Default)]
pub struct Source {
    /// Path on disk, or `<embedded>/NAME` for a built-in file.
    pub path: PathBuf,
    /// The file's text, kept for error locations and for recording.
    pub text: String,
    /// Keys whose value came from the command line instead of the text:
    /// (dotted key, flag), e.g. (`solver.run_in`, `--run-in`). Errors at
    /// such a key name the flag, not a line of the file.
    pub overrides: Vec<(String, String)>,
}

impl Source {
    fn embedded(name: &str) -> Option<Self> {
        EMBEDDED
            .iter()
            .find(|e| e.name == name)
            .map(Self::of_embedded)
    }

    fn of_embedded(e: &Embedded) -> Self {
        Self {
            path: e.path(),
            text: e.text.to_string(),
            overrides: Vec::new(),
        }
    }

    /// The text of `path`: a file, or for `<embedded>/NAME` (`..` taken
    /// lexically) the embedded config of that name.
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        if embedded::is_embedded_path(path) {
            return embedded::at(path)
                .map(Self::of_embedded)
                .ok_or_else(|| ConfigError::Io {
                    file: path.to_path_buf(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        format!(
                            "no such embedded config (embedded: {})",
                            embedded::names(None).join(", ")
                        ),
                    ),
                });
        }
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Ok(Self {
            path: path.to_path_buf(),
            text,
            overrides: Vec::new(),
        })
    }

    fn is_embedded(&self) -> bool {
        embedded::is_embedded_path(&self.path)
    }

    /// The command-line flag that set `key`, if one did.
    pub fn override_flag(&self, key: &str) -> Option<&str> {
        self.overrides
            .iter()
            .rev()
            .find(|(k, _)| k == key)
            .map(|(_, f)| f.as_str())
    }

    /// An `Invalid` error at `key` of this file, with the key's line; an
    /// `Override` error naming the flag when the value came from one.
    pub fn invalid(&self, key: &str, expected: impl Into<String>) -> ConfigError {
        if let Some(flag) = self.override_flag(key) {
            return ConfigError::Override {
                flag: flag.to_string(),
                key: key.to_string(),
                file: self.path.clone(),
                expected: expected.into(),
            };
        }
        ConfigError::Invalid {
            file: self.path.clone(),
            key: key.to_string(),
            line: error::locate_key(&self.text, key),
            expected: expected.into(),
        }
    }

    /// Where `key` is set, for messages of other modules: `FILE:LINE`, `FILE`
    /// when the key is not in the text (a default), or `FLAG (command-line
    /// override of FILE)`.
    pub fn locate(&self, key: &str) -> String {
        if let Some(flag) = self.override_flag(key) {
            return format!("{flag} (command-line override of {})", self.path.display());
        }
        match error::locate_key(&self.text, key) {
            Some(l) => format!("{}:{l}", self.path.display()),
            None => self.path.display().to_string(),
        }
    }

    fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, ConfigError> {
        toml::from_str(&self.text).map_err(|e| {
            let pos = e.span().map(|s| s.start);
            let mut message = e.message().trim_end().to_string();
            if let Some(key) = pos.and_then(|p| error::key_at(&self.text, p)) {
                message = format!("key `{key}`: {message}");
            }
            ConfigError::Parse {
                file: self.path.clone(),
                line: pos.map(|p| error::line_of(&self.text, p)),
                message,
            }
        })
    }
}

/// A validated run with its rig.
#[derive(Clone, Debug)]
pub struct LoadedRun {
    /// The run settings.
    pub run: RunConfig,
    /// The rig it names.
    pub rig: RigConfig,
    /// Text of the run file.
    pub run_source: Source,
    /// Text of the rig file.
    pub rig_source: Source,
}

impl LoadedRun {
    /// Loads and validates a run file and the rig it names (`<embedded>/NAME`
    /// for an embedded one).
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        Self::from_source(Source::read(path)?)
    }

    /// Loads a `--config` argument: the file, or, when there is no file of
    /// that name, the embedded run config it names (see [`resolve`]).
    pub fn from_arg(arg: &Path) -> Result<(Self, Resolved), ConfigError> {
        let r = resolve(arg, Kind::Run)?;
        Ok((Self::from_file(&r.path())?, r))
    }

    /// One of the embedded run configs, e.g. `paper_case1_loose.toml`.
    pub fn embedded(name: &str) -> Result<Self, ConfigError> {
        let src = Source::embedded(name).ok_or_else(|| ConfigError::Io {
            file: PathBuf::from(name),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such embedded config"),
        })?;
        Self::from_source(src)
    }

    /// Parses and validates run text already in memory.
    pub fn from_source(run_source: Source) -> Result<Self, ConfigError> {
        let run: RunConfig = run_source.parse()?;
        let base = run_source.path.parent().unwrap_or(Path::new("."));
        let rig_source = if run_source.is_embedded() {
            embedded::at(&base.join(&run.rig))
                .filter(|e| e.kind == Kind::Rig)
                .map(Source::of_embedded)
                .ok_or_else(|| {
                    run_source.invalid(
                    "rig",
                    "the name of an embedded rig (reference_rig.toml or reference_rig_sfd.toml)",
                )
                })?
        } else if embedded::is_embedded_path(Path::new(&run.rig)) {
            // `rig = "<embedded>/reference_rig.toml"` in a file on disk.
            Source::read(Path::new(&run.rig))?
        } else {
            Source::read(&base.join(&run.rig))?
        };
        let rig: RigConfig = rig_source.parse()?;
        validate::rig(&rig, &rig_source)?;
        validate::run(&run, &rig, &run_source)?;
        Ok(Self {
            run,
            rig,
            run_source,
            rig_source,
        })
    }

    /// Records that `key` of the run (e.g. `solver.run_in`) was set by the
    /// command-line `flag` (e.g. `--run-in`), so that an error at that key
    /// names the flag rather than a line of the file.
    pub fn mark_override(&mut self, key: &str, flag: &str) {
        self.run_source
            .overrides
            .push((key.to_string(), flag.to_string()));
    }

    /// Applies shaft-speed overrides, each `SHAFT=SPEED[,SHAFT=SPEED...]`
    /// (`rpm`, the default, or `hz`; the `--speed` syntax of every
    /// command), then re-validates. `flag` names where they came from in
    /// errors (`--speed`, or `speeds=` of the Python `simulate`).
    pub fn apply_speed_overrides(
        &mut self,
        texts: &[String],
        flag: &str,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        for text in texts {
            for s in crate::report::parse_speed_list(text, true)? {
                let name = s.shaft.as_str();
                if !self.rig.shafts.iter().any(|sh| sh.name == name) {
                    let names: Vec<_> = self.rig.shafts.iter().map(|s| s.name.as_str()).collect();
                    return Err(format!(
                        "{flag} `{text}`: no shaft `{name}` (shafts: {})",
                        names.join(", ")
                    )
                    .into());
                }
                self.run.speeds.insert(name.to_string(), s.rpm);
                self.mark_override(&format!("speeds.{name}"), flag);
            }
        }
        if !texts.is_empty() {
            self.revalidate()?;
        }
        Ok(())
    }

    /// Re-validates after programmatic changes (CLI overrides, sweeps).
    pub fn revalidate(&self) -> Result<(), ConfigError> {
        validate::rig(&self.rig, &self.rig_source)?;
        validate::run(&self.run, &self.rig, &self.run_source)
    }
}

/// Loads and validates a rig file on its own.
pub fn load_rig(path: &Path) -> Result<(RigConfig, Source), ConfigError> {
    let src = Source::read(path)?;
    let rig: RigConfig = src.parse()?;
    validate::rig(&rig, &src)?;
    Ok((rig, src))
}

/// Parses and validates rig text in memory (`name` is used in errors).
pub fn parse_rig(text: &str, name: &str) -> Result<RigConfig, ConfigError> {
    let src = Source {
        path: PathBuf::from(name),
        text: text.to_string(),
        overrides: Vec::new(),
    };
    let rig: RigConfig = src.parse()?;
    validate::rig(&rig, &src)?;
    Ok(rig)
}
