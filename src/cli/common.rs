//! Helpers shared by subcommands.

use rotordaq::config::{DEFAULT_RUN, Kind, LoadedRun, Resolved};
use std::path::{Path, PathBuf};

/// The global `--quiet` and `--verbose` flags.
#[derive(Debug, Clone, Copy, Default)]
pub struct Ui {
    pub quiet: bool,
    pub verbose: bool,
}

static UI: std::sync::OnceLock<Ui> = std::sync::OnceLock::new();

/// Sets the global flags (once, from `main`).
pub fn set_ui(ui: Ui) {
    let _ = UI.set(ui);
}

/// The global flags.
pub fn ui() -> Ui {
    UI.get().copied().unwrap_or_default()
}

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
    if ui().quiet {
        return;
    }
    if let Some(n) = r.note(arg) {
        eprintln!("{n}");
    }
}

/// Applies `--speed` overrides (each a `SHAFT=RPM[,SHAFT=RPM...]` list,
/// `rpm` or `hz`, as in `analyze`) to the run's speeds.
pub fn apply_speeds(
    loaded: &mut LoadedRun,
    speeds: &[String],
) -> Result<(), Box<dyn std::error::Error>> {
    loaded
        .apply_speed_overrides(speeds, "--speed")
        .map_err(|e| e as Box<dyn std::error::Error>)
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

/// The `--json [OUT]` option of every command: JSON to the file OUT, or to
/// stdout for `-` or no value (stdout then carries the JSON only).
pub fn emit_json(out: &Path, text: &str) -> Result<(), String> {
    if json_to_stdout(out) {
        println!("{text}");
        Ok(())
    } else {
        write_json_file(out, &format!("{text}\n"))
    }
}

/// Writes JSON `text` to `out`, refusing to replace a file that is not
/// JSON: `--json` takes an optional value, so `analyze --json run.mcap
/// other.mcap` would otherwise write over the recording `run.mcap`.
pub fn write_json_file(out: &Path, text: &str) -> Result<(), String> {
    if let Ok(mut f) = std::fs::File::open(out) {
        use std::io::Read;
        let mut head = [0u8; 64];
        let n = f.read(&mut head).unwrap_or(0);
        let first = head[..n].iter().find(|b| !b.is_ascii_whitespace());
        if n > 0 && !matches!(first, Some(b'{') | Some(b'[')) {
            return Err(format!(
                "--json {}: the file exists and is not JSON (a recording?); refusing to \
                 overwrite it (give --json a new file name, or `-` for stdout)",
                out.display()
            ));
        }
    }
    std::fs::write(out, text).map_err(|e| format!("{}: cannot write: {e}", out.display()))
}

/// Whether `--json OUT` means stdout.
pub fn json_to_stdout(out: &Path) -> bool {
    out == Path::new("-")
}
