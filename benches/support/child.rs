//! Timing a child process of a benchmark: wall time and peak resident
//! memory (`ru_maxrss` from `wait4`, the child alone).

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// What a child process took.
#[allow(dead_code)]
pub struct Took {
    /// Wall time, s.
    pub wall: f64,
    /// User + system CPU time, s.
    pub cpu: f64,
    /// Peak resident memory, MB.
    pub rss_mb: f64,
    /// Exit status 0.
    pub ok: bool,
}

/// Runs a command, returning (wall s, peak RSS MB, success).
#[allow(dead_code)]
pub fn timed(cmd: &mut Command) -> (f64, f64, bool) {
    let t = run(cmd);
    (t.wall, t.rss_mb, t.ok)
}

/// Runs a command to its end and says what it took.
pub fn run(cmd: &mut Command) -> Took {
    let t = Instant::now();
    let Ok(mut child) = cmd.spawn() else {
        return Took {
            wall: 0.0,
            cpu: 0.0,
            rss_mb: 0.0,
            ok: false,
        };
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
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Took {
        wall,
        cpu: secs(usage.ru_utime) + secs(usage.ru_stime),
        rss_mb: usage.ru_maxrss as f64 / 1024.0,
        ok,
    }
}

/// The median (upper median for an even count).
#[allow(dead_code)]
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `target/release/rotordaq`, or exit with a message saying to build it.
pub fn release_binary() -> PathBuf {
    // CARGO_TARGET_TMPDIR is `<target dir>/tmp`: its parent is the target
    // directory in use (CARGO_TARGET_DIR included).
    let exe = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .map_or_else(
            || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target"),
            PathBuf::from,
        )
        .join("release/rotordaq");
    if !exe.exists() {
        eprintln!(
            "{} missing: run `cargo build --release` first",
            exe.display()
        );
        std::process::exit(1);
    }
    exe
}
