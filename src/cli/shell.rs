//! `rotordaq completions SHELL` and `rotordaq man`: shell completion scripts
//! (clap_complete) and the man page (clap_mangen, roff) generated from the
//! same argument definitions as `--help`, so they cannot drift from it.

use std::io::Write;

/// Arguments of `rotordaq completions`.
#[derive(clap::Args)]
pub struct CompletionArgs {
    /// Shell: bash, zsh, fish, elvish or powershell.
    shell: clap_complete::Shell,
}

/// Arguments of `rotordaq man`.
#[derive(clap::Args)]
pub struct ManArgs {
    /// Write one page per subcommand (`rotordaq.1`, `rotordaq-simulate.1`,
    /// ...) into this directory instead of `rotordaq.1` to stdout.
    #[arg(long, value_name = "DIR")]
    dir: Option<std::path::PathBuf>,
}

/// Prints the completion script for `shell` to stdout, e.g.
/// `rotordaq completions bash > ~/.local/share/bash-completion/completions/rotordaq`.
pub fn completions(a: CompletionArgs) -> Result<(), Box<dyn std::error::Error>> {
    let mut cmd = super::command();
    clap_complete::generate(a.shell, &mut cmd, "rotordaq", &mut std::io::stdout());
    Ok(())
}

/// Prints the man page (roff) to stdout, or writes every page into `--dir`.
pub fn man(a: ManArgs) -> Result<(), Box<dyn std::error::Error>> {
    let cmd = super::command();
    match a.dir {
        None => {
            let mut out = Vec::new();
            clap_mangen::Man::new(cmd).render(&mut out)?;
            std::io::stdout().write_all(&out)?;
        }
        Some(d) => {
            std::fs::create_dir_all(&d)
                .map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
            clap_mangen::generate_to(cmd, &d).map_err(|e| format!("{}: {e}", d.display()))?;
        }
    }
    Ok(())
}
