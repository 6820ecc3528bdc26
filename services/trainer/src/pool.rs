//! The worker pool of `soccer choices` and `soccer experiment`: independent jobs, each
//! deterministic given its inputs, spread over threads, their results kept in job order so
//! the output does not depend on which thread ran what.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// How often the calling thread looks at the pool's progress.
const TICK: Duration = Duration::from_millis(200);

/// Runs `run(i)` for every `i` in `0..jobs` on `workers` threads (at least one), and
/// returns the results in index order; the first error, in that order, is the error. The
/// calling thread calls `tick(finished)` every 200 ms until every job has finished.
pub fn run_parallel<T: Send>(
    jobs: usize,
    workers: usize,
    run: impl Fn(usize) -> anyhow::Result<T> + Sync,
    mut tick: impl FnMut(usize),
) -> anyhow::Result<Vec<T>> {
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<anyhow::Result<T>>>> =
        Mutex::new((0..jobs).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= jobs {
                    break;
                }
                let r = run(i);
                if let Ok(mut v) = results.lock() {
                    v[i] = Some(r);
                }
                finished.fetch_add(1, Ordering::Relaxed);
            });
        }
        while finished.load(Ordering::Relaxed) < jobs {
            std::thread::sleep(TICK);
            tick(finished.load(Ordering::Relaxed));
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a worker panicked"))?;
    results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(anyhow::anyhow!("a job did not run"))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_job_order_whatever_the_workers() {
        for workers in [0, 1, 3, 8] {
            let out = run_parallel(20, workers, |i| Ok(i * i), |_| {}).unwrap();
            assert_eq!(
                out,
                (0..20).map(|i| i * i).collect::<Vec<_>>(),
                "{workers} workers"
            );
        }
    }

    #[test]
    fn the_first_error_in_job_order_is_the_error() {
        let r = run_parallel(
            10,
            4,
            |i| {
                if i == 3 || i == 7 {
                    anyhow::bail!("job {i} failed")
                }
                Ok(i)
            },
            |_| {},
        );
        assert_eq!(r.unwrap_err().to_string(), "job 3 failed");
    }
}
