//! Progress on stderr: an indicatif bar on a terminal; elsewhere (a log file, a pipe, CI) a
//! plain line every few seconds, e.g.
//!
//! ```text
//! Monte Carlo: 420000/1000000 samples, 3 s elapsed, about 4 s left
//! ```
//!
//! so that a long run shows it is alive without filling a log with bar redraws. Short runs (under
//! the interval) print nothing. The interval is [`PLAIN_INTERVAL`], or the number of seconds in
//! the environment variable `GPCSIM_PROGRESS_INTERVAL` (used by the tests).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Seconds between two plain progress lines when stderr is not a terminal.
pub const PLAIN_INTERVAL: Duration = Duration::from_secs(3);

/// The plain lines' interval: [`PLAIN_INTERVAL`] unless `GPCSIM_PROGRESS_INTERVAL` holds a
/// positive number of seconds.
fn plain_interval() -> Duration {
    std::env::var("GPCSIM_PROGRESS_INTERVAL")
        .ok()
        .and_then(|s| s.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0 && *s < 1e6)
        .map_or(PLAIN_INTERVAL, Duration::from_secs_f64)
}

/// Progress of a long computation; updating it is cheap and thread-safe.
pub struct Bar(Mode);

enum Mode {
    Off,
    Terminal(ProgressBar),
    Plain(Mutex<Plain>),
}

/// The state of the plain lines.
struct Plain {
    what: String,
    total: u64,
    started: Instant,
    interval: Duration,
    /// When the last line was printed (the start before the first).
    last: Instant,
    done: u64,
    printed: bool,
}

/// A progress indicator for `total` units of `what` (e.g. `Monte Carlo` samples): nothing for
/// `total == 0`, the bar on a terminal, plain lines otherwise.
pub fn bar(total: u64, what: &str) -> Bar {
    if total == 0 {
        return Bar(Mode::Off);
    }
    if !std::io::stderr().is_terminal() {
        return plain(total, what, plain_interval(), Instant::now());
    }
    let pb = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({eta})") {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(what.to_string());
    Bar(Mode::Terminal(pb))
}

/// Plain lines every `interval`, counted from `started`.
fn plain(total: u64, what: &str, interval: Duration, started: Instant) -> Bar {
    Bar(Mode::Plain(Mutex::new(Plain {
        what: what.to_string(),
        total,
        started,
        interval,
        last: started,
        done: 0,
        printed: false,
    })))
}

impl Bar {
    /// Records that `done` of the total units are done.
    pub fn set(&self, done: u64) {
        match &self.0 {
            Mode::Off => {}
            Mode::Terminal(pb) => pb.set_position(done),
            Mode::Plain(state) => {
                if let Some(line) = lock(state).update(done, Instant::now()) {
                    emit(&line);
                }
            }
        }
    }

    /// Ends the indicator: clears the bar; a plain indicator that printed anything prints a
    /// last line with the total time.
    pub fn finish(&self) {
        match &self.0 {
            Mode::Off => {}
            Mode::Terminal(pb) => pb.finish_and_clear(),
            Mode::Plain(state) => {
                if let Some(line) = lock(state).finish(Instant::now()) {
                    emit(&line);
                }
            }
        }
    }
}

fn lock(state: &Mutex<Plain>) -> std::sync::MutexGuard<'_, Plain> {
    state
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn emit(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

impl Plain {
    /// The line to print now, if the interval has passed since the last one.
    fn update(&mut self, done: u64, now: Instant) -> Option<String> {
        self.done = done.min(self.total);
        if now.saturating_duration_since(self.last) < self.interval || self.done >= self.total {
            return None;
        }
        self.last = now;
        self.printed = true;
        Some(self.line(now))
    }

    /// The last line, only if an earlier one was printed.
    fn finish(&mut self, now: Instant) -> Option<String> {
        if !self.printed {
            return None;
        }
        self.printed = false;
        let elapsed = now.saturating_duration_since(self.started).as_secs_f64();
        Some(format!(
            "{}: {}/{} {}, done in {}",
            self.what,
            self.done,
            self.total,
            unit(&self.what),
            seconds(elapsed)
        ))
    }

    fn line(&self, now: Instant) -> String {
        let elapsed = now.saturating_duration_since(self.started).as_secs_f64();
        let left = if self.done == 0 {
            String::new()
        } else {
            let rate = self.done as f64 / elapsed.max(1e-9);
            format!(
                ", about {} left",
                seconds((self.total - self.done) as f64 / rate)
            )
        };
        format!(
            "{}: {}/{} {}, {} elapsed{left}",
            self.what,
            self.done,
            self.total,
            unit(&self.what),
            seconds(elapsed)
        )
    }
}

/// What the units of a computation are called.
fn unit(what: &str) -> &'static str {
    if what.contains("Monte Carlo") {
        "samples"
    } else {
        "done"
    }
}

/// `3 s`, `12 min 5 s` or `2 h 3 min`.
fn seconds(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {} s", s / 60, s % 60),
        _ => format!("{} h {} min", s / 3600, s % 3600 / 60),
    }
}

/// A status line of a long study (such as `convergence`): printed at once on a terminal;
/// elsewhere only once the study has run for the interval, so that a short run that fails says
/// nothing but its one-line error.
pub struct Status {
    started: Instant,
    quiet_until: Duration,
}

impl Default for Status {
    fn default() -> Self {
        Self::new()
    }
}

impl Status {
    /// Status lines from now on.
    pub fn new() -> Self {
        let quiet_until = if std::io::stderr().is_terminal() {
            Duration::ZERO
        } else {
            plain_interval()
        };
        Self {
            started: Instant::now(),
            quiet_until,
        }
    }

    /// Prints `line` (prefixed by `what: `) unless it is too early for it.
    pub fn say(&self, what: &str, line: &str) {
        if self.started.elapsed() >= self.quiet_until {
            emit(&format!("{what}: {line}"));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(total: u64, interval: f64, t0: Instant) -> Plain {
        Plain {
            what: "Monte Carlo".into(),
            total,
            started: t0,
            interval: Duration::from_secs_f64(interval),
            last: t0,
            done: 0,
            printed: false,
        }
    }

    #[test]
    fn plain_lines_come_every_interval_with_the_time_left() {
        let t0 = Instant::now();
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        let mut p = state(1_000_000, 3.0, t0);
        // Nothing before the interval.
        assert_eq!(p.update(100_000, at(1.0)), None);
        assert_eq!(
            p.update(420_000, at(3.0)).as_deref(),
            Some("Monte Carlo: 420000/1000000 samples, 3 s elapsed, about 4 s left")
        );
        // Not again until another interval has passed.
        assert_eq!(p.update(500_000, at(5.0)), None);
        assert_eq!(
            p.update(600_000, at(6.0)).as_deref(),
            Some("Monte Carlo: 600000/1000000 samples, 6 s elapsed, about 4 s left")
        );
        // All done: no progress line, and the last line says how long it took.
        assert_eq!(p.update(1_000_000, at(9.5)), None);
        assert_eq!(
            p.finish(at(9.5)).as_deref(),
            Some("Monte Carlo: 1000000/1000000 samples, done in 10 s")
        );
        assert_eq!(p.finish(at(9.6)), None);
    }

    #[test]
    fn short_runs_print_nothing() {
        let t0 = Instant::now();
        let mut p = state(1000, 3.0, t0);
        assert_eq!(p.update(500, t0 + Duration::from_millis(10)), None);
        assert_eq!(p.update(1000, t0 + Duration::from_millis(20)), None);
        assert_eq!(p.finish(t0 + Duration::from_millis(30)), None);
        let off = bar(0, "Monte Carlo");
        off.set(5);
        off.finish();
    }

    #[test]
    fn durations_read_naturally() {
        assert_eq!(seconds(0.4), "0 s");
        assert_eq!(seconds(59.4), "59 s");
        assert_eq!(seconds(125.0), "2 min 5 s");
        assert_eq!(seconds(7380.0), "2 h 3 min");
        assert_eq!(seconds(f64::NAN), "0 s");
    }
}
