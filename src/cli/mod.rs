//! Argument parsing and dispatch. Results go to stdout, diagnostics to
//! stderr; any error exits with status 1.

mod analyze;
mod common;
mod compare;
mod configs;
mod dataset;
mod demo;
mod export;
mod import;
mod info;
mod modes;
mod shell;
mod simulate;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::process::ExitCode;

/// Virtual DAQ and analyzer for a dual-rotor rig with a loose bearing pedestal.
#[derive(Parser)]
#[command(
    name = "rotordaq",
    version = concat!(env!("CARGO_PKG_VERSION"), " (", env!("ROTORDAQ_GIT_COMMIT"), ")"),
    propagate_version = true,
    about
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// No progress and no notes on stderr (errors and warnings still go
    /// there); the summary on stdout stays.
    #[arg(long, short, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// The full detail on stdout (`analyze`, `demo`: every spectrum, order,
    /// orbit, subharmonic test and vector; the default is a one-screen
    /// summary).
    #[arg(long, short, global = true)]
    verbose: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a run (default: the paper's case 1 with the loosened pedestal).
    Simulate(simulate::Args),
    /// Natural frequencies, damping ratios and whirl at given speeds.
    Modes(modes::ModesArgs),
    /// Campbell diagram: natural frequencies over a speed range.
    Campbell(modes::CampbellArgs),
    /// Linear steady-state unbalance response at every node.
    UnbalanceResponse(modes::UnbalanceArgs),
    /// Channels, rates, durations, message counts and metadata of a log
    /// (exit status 2 when the file is damaged or unfinished).
    Info(info::Args),
    /// Waveforms of a log to WAV or CSV.
    Export(export::Args),
    /// A recording from another tool (CSV, WAV, NumPy, MATLAB, TDMS) as a log.
    Import(import::Args),
    /// Spectra, orders, orbits and a fault diagnosis of a log.
    Analyze(analyze::Args),
    /// Two logs side by side (e.g. simulated against experimental) with
    /// agreement scores per feature family.
    Compare(compare::Args),
    /// Simulate the paper's case 1 (loose and normal), record, analyze and
    /// write HTML reports of both.
    Demo(demo::Args),
    /// A labelled synthetic dataset from a sweep file (one MCAP and one
    /// manifest row per run; resumable, shardable), or `dataset merge`.
    Dataset(dataset::Args),
    /// The config files built into the binary: `list`, `show NAME`, `copy
    /// NAME DIR` (any `--config NAME` takes one when no file NAME exists).
    Configs(configs::Args),
    /// Shell completion script for bash, zsh, fish, elvish or powershell,
    /// to stdout.
    Completions(shell::CompletionArgs),
    /// The man page (roff) to stdout, or one page per subcommand with
    /// `--dir DIR`.
    Man(shell::ManArgs),
}

/// The argument definitions: `Cli`'s, with every value allowed to be a
/// negative number (`--x -1` as well as `--x=-1`). `--help`, the
/// completions and the man page all come from this.
fn command() -> clap::Command {
    fn negatives(cmd: clap::Command) -> clap::Command {
        cmd.mut_args(|a| {
            if a.get_action().takes_values() {
                a.allow_negative_numbers(true)
            } else {
                a
            }
        })
        .mut_subcommands(negatives)
    }
    negatives(Cli::command())
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = match Cli::from_arg_matches(&command().get_matches()) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    common::set_ui(common::Ui {
        quiet: cli.quiet,
        verbose: cli.verbose,
    });
    let result = match cli.command {
        Command::Simulate(a) => simulate::run(a),
        Command::Modes(a) => modes::modes(a),
        Command::Campbell(a) => modes::campbell(a),
        Command::UnbalanceResponse(a) => modes::unbalance(a),
        Command::Info(a) => match info::run(a) {
            Ok(true) => return ExitCode::from(2),
            Ok(false) => Ok(()),
            Err(e) => Err(e),
        },
        Command::Export(a) => export::run(a),
        Command::Import(a) => import::run(a),
        Command::Analyze(a) => analyze::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Dataset(a) => dataset::run(a),
        Command::Configs(a) => configs::run(a),
        Command::Completions(a) => shell::completions(a),
        Command::Man(a) => shell::man(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
