//! Progress of long work on stderr: a bar redrawn in place on a terminal
//! (indicatif, with percentage, elapsed time and ETA), plain periodic lines
//! elsewhere (batch logs of Slurm or Kubernetes, where `\r` redraws would
//! pile up), or nothing.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::Instant;

/// How progress is shown on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ProgressMode {
    /// Nothing.
    #[default]
    Off,
    /// A bar redrawn in place (a terminal).
    Bar,
    /// A plain line every so many seconds of wall time.
    Lines(f64),
}

impl ProgressMode {
    /// The default of the CLI: a bar when stderr is a terminal, else a
    /// line every `every` seconds (none when `every` is 0), nothing when
    /// `quiet`.
    pub fn auto(every: f64, quiet: bool) -> Self {
        if quiet {
            ProgressMode::Off
        } else if stderr_is_terminal() {
            ProgressMode::Bar
        } else if every > 0.0 {
            ProgressMode::Lines(every)
        } else {
            ProgressMode::Off
        }
    }
}

/// Whether stderr is a terminal.
pub fn stderr_is_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// What a [`Meter`] counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unit {
    /// Whole items (e.g. runs of a sweep).
    Items(&'static str),
    /// Steps of a computation, shown only through the caller's message
    /// (e.g. `t = 1.500 s of 3.000 s`) and the percentage.
    Steps,
}

/// One progress display: a bar or periodic lines, of `total` units.
pub struct Meter {
    mode: ProgressMode,
    label: String,
    unit: Unit,
    total: u64,
    done: u64,
    note: String,
    start: Instant,
    last: Option<Instant>,
    bar: Option<ProgressBar>,
}

impl Meter {
    /// A meter of `total` units.
    pub fn new(mode: ProgressMode, label: &str, unit: Unit, total: u64) -> Self {
        let bar = (mode == ProgressMode::Bar).then(|| {
            let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            let template = match unit {
                Unit::Items(_) => {
                    "{prefix} [{bar:30}] {pos}/{len} {msg} ({percent}%, {elapsed} elapsed, ETA {eta})"
                }
                Unit::Steps => {
                    "{prefix} [{bar:30}] {msg} ({percent}%, {elapsed} elapsed, ETA {eta})"
                }
            };
            if let Ok(s) = ProgressStyle::with_template(template) {
                b.set_style(s.progress_chars("#>."));
            }
            b.set_prefix(label.to_string());
            b
        });
        let m = Self {
            mode,
            label: label.to_string(),
            unit,
            total,
            done: 0,
            note: String::new(),
            start: Instant::now(),
            last: None,
            bar,
        };
        m.update_bar();
        m
    }

    /// Sets the units done and a note (e.g. `2 failed`, or the whole
    /// message of [`Unit::Steps`]); a line is printed when its period has
    /// passed.
    pub fn set(&mut self, done: u64, note: &str) {
        self.done = done.min(self.total);
        if note != self.note {
            self.note = note.to_string();
        }
        match self.mode {
            ProgressMode::Off => {}
            ProgressMode::Bar => self.update_bar(),
            ProgressMode::Lines(every) => {
                let now = Instant::now();
                let due = match self.last {
                    None => now.duration_since(self.start).as_secs_f64() >= every,
                    Some(l) => now.duration_since(l).as_secs_f64() >= every,
                };
                if due {
                    self.line();
                }
            }
        }
    }

    /// Prints a line now (lines mode; a start or end line).
    pub fn line_now(&mut self) {
        if let ProgressMode::Lines(_) = self.mode {
            self.line();
        }
    }

    /// Ends the display: the bar is left drawn at its last state.
    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            self.update_bar_of(&b);
            b.abandon();
        }
    }

    fn update_bar(&self) {
        if let Some(b) = &self.bar {
            self.update_bar_of(b);
        }
    }

    fn update_bar_of(&self, b: &ProgressBar) {
        b.set_position(self.done);
        b.set_message(self.note.clone());
    }

    fn line(&mut self) {
        let now = Instant::now();
        self.last = Some(now);
        let el = now.duration_since(self.start).as_secs_f64();
        let eta = if self.done > 0 {
            fmt_secs(el / self.done as f64 * (self.total - self.done) as f64)
        } else {
            "--".into()
        };
        let pct = 100.0 * self.done as f64 / self.total.max(1) as f64;
        match self.unit {
            Unit::Items(name) => {
                let note = if self.note.is_empty() {
                    String::new()
                } else {
                    format!(", {}", self.note)
                };
                let rate = if el > 0.0 {
                    format!("{:.2} {name}/s", self.done as f64 / el)
                } else {
                    format!("-- {name}/s")
                };
                eprintln!(
                    "progress: {}/{} {name}{note}, {rate}, {} elapsed, ETA {eta}",
                    self.done,
                    self.total,
                    fmt_secs(el)
                );
            }
            Unit::Steps => eprintln!(
                "progress: {} {} ({pct:.0}%), {} elapsed, ETA {eta}",
                self.label,
                self.note,
                fmt_secs(el)
            ),
        }
    }
}

impl Drop for Meter {
    fn drop(&mut self) {
        self.finish();
    }
}

/// A [`Meter`] of one simulation: the run-in, then the output time, as the
/// solver reports them ([`crate::solver::transient::RunObserver::progress`]).
pub struct RunMeter {
    meter: Meter,
    dt: f64,
    run_in_steps: u64,
    out_steps: u64,
}

impl RunMeter {
    /// For a run of `run_in` s then `duration` s at step `dt`.
    pub fn new(mode: ProgressMode, run_in: f64, duration: f64, dt: f64) -> Self {
        let run_in_steps = (run_in / dt).round() as u64;
        let out_steps = (duration / dt).round() as u64;
        Self {
            meter: Meter::new(mode, "simulate", Unit::Steps, run_in_steps + out_steps),
            dt,
            run_in_steps,
            out_steps,
        }
    }

    /// `done` of the run's steps; `run_in` while in the run-in.
    pub fn update(&mut self, done: u64, run_in: bool) {
        if self.meter.mode == ProgressMode::Off {
            return; // no message to format (dataset workers, library use)
        }
        let msg = if run_in {
            format!(
                "run-in {:.2} s of {:.2} s",
                done as f64 * self.dt,
                self.run_in_steps as f64 * self.dt
            )
        } else {
            format!(
                "t = {:.3} s of {:.3} s",
                done.saturating_sub(self.run_in_steps) as f64 * self.dt,
                self.out_steps as f64 * self.dt
            )
        };
        self.meter.set(done, &msg);
    }
}

/// `1h02m`, `3m05s`, `12s`.
pub fn fmt_secs(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_as_hours_minutes_seconds() {
        assert_eq!(fmt_secs(0.4), "0s");
        assert_eq!(fmt_secs(59.6), "1m00s");
        assert_eq!(fmt_secs(185.0), "3m05s");
        assert_eq!(fmt_secs(3720.0), "1h02m");
        assert_eq!(fmt_secs(-3.0), "0s");
    }

    #[test]
    fn done_never_exceeds_the_total() {
        let mut m = Meter::new(ProgressMode::Off, "t", Unit::Items("runs"), 4);
        m.set(9, "");
        assert_eq!(m.done, 4);
        m.set(2, "1 failed");
        assert_eq!((m.done, m.note.as_str()), (2, "1 failed"));
    }
}
