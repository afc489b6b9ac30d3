//! `rotordaq configs list|show NAME|copy NAME DIR`: the config files built
//! into the binary (see `rotordaq::config::embedded`).

use super::common::CliResult;
use rotordaq::config::EMBEDDED;
use rotordaq::config::embedded::{copy, find, unknown};
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `configs`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Every embedded config: name, kind (run, rig, sweep, diagnosis) and
    /// the first line of its comment.
    List,
    /// Print an embedded config exactly as built in (`show X > x.toml`
    /// gives the file byte for byte).
    Show {
        /// Its name, e.g. `paper_case1_normal.toml` (`.toml` optional).
        name: String,
    },
    /// Write an embedded config to DIR (created), with the files it names
    /// (a run's rig; a sweep's base run and rig), so that it loads from
    /// there as a normal file.
    Copy {
        /// Its name, e.g. `paper_case1_normal.toml` (`.toml` optional).
        name: String,
        /// Directory to write to.
        dir: PathBuf,
        /// Replace files that already exist.
        #[arg(long)]
        force: bool,
    },
}

/// Runs `configs`.
pub fn run(args: Args) -> CliResult {
    match args.command {
        Sub::List => {
            let w = EMBEDDED.iter().map(|e| e.name.len()).max().unwrap_or(4);
            let mut out = String::new();
            out.push_str(&format!("{:<w$}  {:<9}  description\n", "name", "kind"));
            for e in EMBEDDED {
                out.push_str(&format!(
                    "{:<w$}  {:<9}  {}\n",
                    e.name,
                    e.kind.name(),
                    e.description(72)
                ));
            }
            write_stdout(out.as_bytes())
        }
        Sub::Show { name } => {
            let e = find(&name).ok_or_else(|| unknown(&name))?;
            write_stdout(e.text.as_bytes())
        }
        Sub::Copy { name, dir, force } => {
            for p in copy(&name, &dir, force)? {
                println!("wrote {}", p.display());
            }
            Ok(())
        }
    }
}

fn write_stdout(bytes: &[u8]) -> CliResult {
    let mut o = std::io::stdout().lock();
    o.write_all(bytes)
        .and_then(|()| o.flush())
        .map_err(|e| format!("stdout: cannot write: {e}").into())
}
