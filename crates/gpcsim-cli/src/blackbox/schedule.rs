//! Many batches, `jobs` at a time: worker threads take the next batch from a shared counter
//! and send what they ran to the caller's thread, which records each batch as it completes.
//!
//! After a batch fails (twice), no new batch is started; those already running finish and are
//! recorded, so that a rerun does not repeat them. Then the first error is returned.

use super::{BlackBox, BlackBoxError};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

/// A batch that completed.
#[derive(Debug, Clone)]
pub struct Completed {
    /// 0-based batch number.
    pub batch: usize,
    /// Its design rows.
    pub rows: Vec<usize>,
    /// The output names.
    pub names: Vec<String>,
    /// `rows.len() × names.len()` values, row-major.
    pub values: Vec<f64>,
    /// How many runs it took.
    pub attempts: usize,
    /// The successful run's own time.
    pub run_time: Duration,
    /// Time beyond the run (see [`super::batch::BatchOutput::overhead`]).
    pub overhead: Duration,
}

/// Runs every batch of `batches` (lists of rows of `points`) on `black_box`, `jobs` at a
/// time, and hands each completed batch to `record` on the calling thread, in completion
/// order. `names` holds the output names if known (from an earlier, interrupted run).
///
/// Returns the first batch error, or the first error of `record` (which also stops new
/// batches).
pub fn run_batches(
    black_box: &BlackBox,
    points: &[f64],
    batches: &[Vec<usize>],
    jobs: usize,
    names: Option<Vec<String>>,
    mut record: impl FnMut(Completed) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let pinned = OnceLock::new();
    if let Some(names) = names {
        let _ = pinned.set(names);
    }
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let (send, receive) = mpsc::channel::<Result<Completed, BlackBoxError>>();
    let jobs = jobs.clamp(1, batches.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            let send = send.clone();
            let (next, stop, pinned) = (&next, &stop, &pinned);
            scope.spawn(move || {
                while !stop.load(Ordering::SeqCst) {
                    let batch = next.fetch_add(1, Ordering::SeqCst);
                    let Some(rows) = batches.get(batch) else {
                        break;
                    };
                    let result =
                        black_box
                            .run_batch(batch, points, rows, pinned)
                            .map(|out| Completed {
                                batch,
                                rows: rows.clone(),
                                names: out.names,
                                values: out.values,
                                attempts: out.attempts,
                                run_time: out.run_time,
                                overhead: out.overhead,
                            });
                    if result.is_err() {
                        stop.store(true, Ordering::SeqCst);
                    }
                    if send.send(result).is_err() {
                        break;
                    }
                }
            });
        }
        drop(send);
        let mut first_error: Option<anyhow::Error> = None;
        for result in receive {
            match result {
                Ok(done) => {
                    if let Err(e) = record(done)
                        && first_error.is_none()
                    {
                        stop.store(true, Ordering::SeqCst);
                        first_error = Some(e);
                    }
                }
                Err(e) => {
                    stop.store(true, Ordering::SeqCst);
                    if first_error.is_none() {
                        first_error = Some(e.into());
                    }
                }
            }
        }
        first_error.map_or(Ok(()), Err)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    #[test]
    fn batches_run_in_parallel_and_all_rows_come_back() {
        let black_box = BlackBox {
            command: "sleep 0.3; awk -F, 'NR==1{print \"y\"} NR>1{print 2*$1}'".into(),
            inputs: vec!["x".into()],
            timeout: None,
        };
        let points: Vec<f64> = (0..8).map(f64::from).collect();
        let batches: Vec<Vec<usize>> = (0..4).map(|b| vec![2 * b, 2 * b + 1]).collect();
        let mut got = vec![f64::NAN; 8];
        let start = Instant::now();
        run_batches(&black_box, &points, &batches, 4, None, |done| {
            for (i, &r) in done.rows.iter().enumerate() {
                got[r] = done.values[i];
            }
            Ok(())
        })
        .unwrap();
        // Four batches of 0.3 s each, four at a time: well under the 1.2 s one at a time takes.
        assert!(
            start.elapsed() < Duration::from_millis(1100),
            "{:?}",
            start.elapsed()
        );
        assert_eq!(got, (0..8).map(|i| 2.0 * f64::from(i)).collect::<Vec<_>>());
    }

    #[test]
    fn a_failure_stops_new_batches_and_is_returned() {
        let black_box = BlackBox {
            command: "awk -F, 'NR==1{print \"y\"} NR>1{ if ($1 == 2) exit 4; print $1 }'".into(),
            inputs: vec!["x".into()],
            timeout: None,
        };
        let points: Vec<f64> = (0..6).map(f64::from).collect();
        let batches: Vec<Vec<usize>> = (0..6).map(|r| vec![r]).collect();
        let mut recorded = Vec::new();
        let e = run_batches(&black_box, &points, &batches, 1, None, |done| {
            recorded.push(done.batch);
            Ok(())
        })
        .unwrap_err();
        let e = e.downcast::<BlackBoxError>().unwrap();
        assert_eq!((e.batch, e.rows.clone()), (2, vec![2]));
        // One job: batches 0 and 1 completed before, none started after.
        assert_eq!(recorded, [0, 1]);
    }
}
