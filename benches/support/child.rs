//! Timing a child process of a benchmark: wall time and peak resident
//! memory (`ru_maxrss` from `wait4`, the child alone).

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// Runs a command, returning (wall s, peak RSS MB, success).
pub fn timed(cmd: &mut Command) -> (f64, f64, bool) {
    let t = Instant::now();
    let Ok(mut child) = cmd.spawn() else {
        return (0.0, 0.0, false);
    };
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: an all-zero rusage is valid; wait4 fills it for our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: pid is our child, status and usage point to live locals.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let wall = t.elapsed().as_secs_f64();
    let ok = r == pid && libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
    // Reaped by wait4; keep the handle from trying again.
    std::mem::forget(child.stdin.take());
    std::mem::forget(child);
    (wall, usage.ru_maxrss as f64 / 1024.0, ok)
}

/// The median (upper median for an even count).
#[allow(dead_code)]
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `target/release/rotordaq`, or exit with a message saying to build it.
pub fn release_binary() -> PathBuf {
    let exe = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/release/rotordaq");
    if !exe.exists() {
        eprintln!(
            "{} missing: run `cargo build --release` first",
            exe.display()
        );
        std::process::exit(1);
    }
    exe
}
