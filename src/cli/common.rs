//! Helpers shared by subcommands.

use rotordaq::config::{DEFAULT_RUN, Kind, LoadedRun, Resolved};
use std::path::{Path, PathBuf};

/// Boxed error for the CLI.
pub type CliResult = Result<(), Box<dyn std::error::Error>>;

/// Loads `--config FILE` (or, with no such file, the embedded run config
/// of that name, said on stderr) or the embedded default run.
pub fn load(config: &Option<PathBuf>) -> Result<LoadedRun, Box<dyn std::error::Error>> {
    Ok(match config {
        Some(p) => {
            let (loaded, r) = LoadedRun::from_arg(p)?;
            note(&r, p);
            loaded
        }
        None => LoadedRun::embedded(DEFAULT_RUN)?,
    })
}

/// Finds the `kind` config `arg` names (a file, or else an embedded one,
/// said on stderr); see [`rotordaq::config::resolve`].
pub fn resolve(arg: &Path, kind: Kind) -> Result<Resolved, Box<dyn std::error::Error>> {
    let r = rotordaq::config::resolve(arg, kind)?;
    note(&r, arg);
    Ok(r)
}

fn note(r: &Resolved, arg: &Path) {
    if let Some(n) = r.note(arg) {
        eprintln!("{n}");
    }
}

/// Applies `SHAFT=RPM` overrides to the run's speeds.
pub fn apply_speeds(
    loaded: &mut LoadedRun,
    speeds: &[String],
) -> Result<(), Box<dyn std::error::Error>> {
    for s in speeds {
        let (name, rpm) = s
            .split_once('=')
            .ok_or_else(|| format!("--speed `{s}`: expected SHAFT=RPM, e.g. inner=4200"))?;
        let rpm: f64 = rpm
            .trim()
            .trim_end_matches("rpm")
            .parse()
            .map_err(|_| format!("--speed `{s}`: `{rpm}` is not a number of rpm"))?;
        if !loaded.rig.shafts.iter().any(|sh| sh.name == name) {
            let names: Vec<_> = loaded.rig.shafts.iter().map(|s| s.name.as_str()).collect();
            return Err(format!(
                "--speed `{s}`: no shaft `{name}` (shafts: {})",
                names.join(", ")
            )
            .into());
        }
        loaded.run.speeds.insert(name.to_string(), rpm);
        loaded.mark_override(&format!("speeds.{name}"), "--speed");
    }
    if !speeds.is_empty() {
        loaded.revalidate()?;
    }
    Ok(())
}

/// Refuses outputs that are the same file as an input or as each other
/// (by device and inode; see [`rotordaq::fsutil::check_outputs`]). `None`
/// entries (options not given) are skipped.
pub fn check_outputs(
    inputs: &[(&str, Option<&Path>)],
    outputs: &[(&str, Option<&Path>)],
) -> Result<(), String> {
    let iv: Vec<(&str, &Path)> = inputs
        .iter()
        .filter_map(|(w, p)| p.map(|p| (*w, p)))
        .collect();
    let ov: Vec<(&str, &Path)> = outputs
        .iter()
        .filter_map(|(w, p)| p.map(|p| (*w, p)))
        .collect();
    rotordaq::fsutil::check_outputs(&iv, &ov)
}
