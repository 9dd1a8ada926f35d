//! Running one command line through `sh -c`, with its stdin given and a timeout.
//!
//! The command runs in a process group of its own, so that a timeout kills everything it
//! started (a shell script's `sleep` included), not only the shell. stdin is written, stdout
//! and stderr are read on threads of their own, so that a command that writes much before it
//! reads all its input cannot dead-lock with us. The timeout is a thread that waits on a
//! channel (no polling), so a batch costs no more than the command's own run time plus the
//! spawn and a few thread starts.

use super::{BatchError, STDERR_LINE_CHARS, STDERR_TAIL_LINES};
use std::io::{Read, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Most bytes of stderr kept (its end): enough for the last lines of any sane message.
const STDERR_KEPT_BYTES: usize = 64 * 1024;

/// What a successful run gave.
#[derive(Debug, Clone)]
pub struct ProcessOutput {
    /// Everything written on stdout.
    pub stdout: String,
    /// From the spawn to the exit, as seen from here: the command's own time.
    pub run_time: Duration,
}

/// Runs `sh -c command` with `stdin` as its standard input; a non-zero exit, a timeout and a
/// failure to start are errors (see [`BatchError`]).
pub fn run_command(
    command: &str,
    stdin: &str,
    timeout: Option<Duration>,
) -> Result<ProcessOutput, BatchError> {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(command)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()
        .map_err(|e| BatchError::Spawn {
            message: format!("sh: {e}"),
        })?;
    let started = Instant::now();
    let pid = child.id();
    let mut input = child.stdin.take().expect("stdin is piped");
    let mut output = child.stdout.take().expect("stdout is piped");
    let mut errors = child.stderr.take().expect("stderr is piped");
    let timed_out = AtomicBool::new(false);
    let (stop, stopped) = mpsc::channel::<()>();

    let (stdout, stderr, status) = std::thread::scope(|scope| {
        // A command may exit without reading all its input: the broken pipe is no error.
        scope.spawn(move || {
            let _ = input.write_all(stdin.as_bytes());
        });
        let stderr = scope.spawn(move || {
            let mut kept = Vec::new();
            let mut chunk = [0u8; 8192];
            while let Ok(n) = errors.read(&mut chunk) {
                if n == 0 {
                    break;
                }
                kept.extend_from_slice(&chunk[..n]);
                if kept.len() > 2 * STDERR_KEPT_BYTES {
                    kept.drain(..kept.len() - STDERR_KEPT_BYTES);
                }
            }
            kept
        });
        if let Some(limit) = timeout {
            let timed_out = &timed_out;
            scope.spawn(move || {
                if let Err(mpsc::RecvTimeoutError::Timeout) = stopped.recv_timeout(limit) {
                    timed_out.store(true, Ordering::SeqCst);
                    kill_group(pid);
                }
            });
        }
        let mut stdout = Vec::new();
        let _ = output.read_to_end(&mut stdout);
        let status = child.wait();
        let _ = stop.send(());
        (stdout, stderr.join().unwrap_or_default(), status)
    });
    let run_time = started.elapsed();
    if timed_out.load(Ordering::SeqCst) {
        return Err(BatchError::Timeout {
            seconds: timeout.map_or(0.0, |t| t.as_secs_f64()),
        });
    }
    let status = status.map_err(|e| BatchError::Spawn {
        message: format!("waiting for the command: {e}"),
    })?;
    if !status.success() {
        let stderr = tail_lines(&stderr);
        return Err(match (status.code(), status.signal()) {
            (Some(127), _) => BatchError::NotFound { stderr },
            (Some(code), _) => BatchError::Failed {
                status: format!("exited with status {code}"),
                stderr,
            },
            (None, Some(signal)) => BatchError::Failed {
                status: format!("was killed by signal {signal}"),
                stderr,
            },
            (None, None) => BatchError::Failed {
                status: "ended abnormally".to_string(),
                stderr,
            },
        });
    }
    Ok(ProcessOutput {
        stdout: String::from_utf8_lossy(&stdout).into_owned(),
        run_time,
    })
}

/// Kills the process group `pid` leads (the shell and all it started).
fn kill_group(pid: u32) {
    // The shell's `kill` takes a negative id for a group (dash refuses a `--` before it); no
    // libc binding needed for a rare event.
    let _ = Command::new("sh")
        .arg("-c")
        .arg(format!("kill -KILL -{pid}"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
}

/// The last non-blank lines of stderr, each cut to [`STDERR_LINE_CHARS`].
fn tail_lines(stderr: &[u8]) -> Vec<String> {
    let text = String::from_utf8_lossy(stderr);
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(STDERR_TAIL_LINES)..]
        .iter()
        .map(|l| {
            let l = l.trim();
            match l.char_indices().nth(STDERR_LINE_CHARS) {
                Some((at, _)) => format!("{}…", &l[..at]),
                None => l.to_string(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stdin_reaches_the_command_and_stdout_comes_back() {
        let out = run_command("tr a-z A-Z", "abc\n", None).unwrap();
        assert_eq!(out.stdout, "ABC\n");
    }

    #[test]
    fn failures_are_told_apart() {
        let e = run_command("echo one >&2; echo two >&2; exit 3", "", None).unwrap_err();
        assert_eq!(
            e,
            BatchError::Failed {
                status: "exited with status 3".into(),
                stderr: vec!["one".into(), "two".into()]
            }
        );
        let e = run_command("no-such-command-gpcsim-test", "", None).unwrap_err();
        assert!(matches!(e, BatchError::NotFound { .. }), "{e:?}");
        let e = run_command("kill -TERM $$", "", None).unwrap_err();
        assert!(e.to_string().contains("signal 15"), "{e}");
    }

    #[test]
    fn a_timeout_kills_the_whole_group_promptly() {
        let start = Instant::now();
        // The shell waits for `sleep`, which holds stdout open: only a group kill ends both.
        let e =
            run_command("sleep 30; echo late", "", Some(Duration::from_millis(200))).unwrap_err();
        assert_eq!(e, BatchError::Timeout { seconds: 0.2 });
        assert!(start.elapsed() < Duration::from_secs(10));
    }

    #[test]
    fn a_command_that_ignores_its_input_is_fine() {
        let big = "x\n".repeat(1 << 20);
        let out = run_command("echo y", &big, None).unwrap();
        assert_eq!(out.stdout, "y\n");
    }

    #[test]
    fn only_the_last_lines_of_stderr_are_kept() {
        let text: String = (0..20).map(|i| format!("line {i}\n")).collect();
        let tail = tail_lines(text.as_bytes());
        assert_eq!(tail.len(), STDERR_TAIL_LINES);
        assert_eq!(tail.last().unwrap(), "line 19");
        let long = "é".repeat(STDERR_LINE_CHARS + 10);
        assert_eq!(
            tail_lines(long.as_bytes())[0].chars().count(),
            STDERR_LINE_CHARS + 1
        );
    }
}
