use super::*;

fn policy() -> RestartPolicy {
    RestartPolicy {
        max_restarts: 3,
        window_ns: 10_000_000_000,
        backoff_initial_ns: 50_000_000,
        backoff_max_ns: 300_000_000,
        hang_timeout_ns: 500_000_000,
        startup_timeout_ns: 5_000_000_000,
    }
}

const MS: u64 = 1_000_000;

fn report(pid: u32, wakeups: &[u64]) -> Progress {
    let mut p = Progress {
        pid,
        loops: wakeups.len() as u8,
        ..Progress::default()
    };
    p.wakeups[..wakeups.len()].copy_from_slice(wakeups);
    p
}

#[test]
fn a_service_without_a_first_report_is_hung_after_the_start_up_time() {
    let p = policy();
    let l = Liveness::default();
    assert_eq!(l.hang(5000 * MS, 0, &p), None);
    assert_eq!(
        l.hang(5001 * MS, 0, &p),
        Some(Hang::NoFirstReport {
            waited_ns: 5001 * MS
        })
    );
}

#[test]
fn a_loop_that_stops_moving_is_hung_and_one_that_moves_is_not() {
    let p = policy();
    let mut l = Liveness::default();
    l.observe(&report(7, &[1, 1]), 7, 100 * MS);
    // Loop 0 keeps waking (on input or its deadline), loop 1 stops at 300 ms.
    for t in (150..=800).step_by(50) {
        let c1 = if t <= 300 { t } else { 300 };
        l.observe(&report(7, &[t, c1]), 7, t * MS);
    }
    assert_eq!(l.hang(800 * MS, 0, &p), None, "500 ms since loop 1 moved");
    assert_eq!(
        l.hang(801 * MS, 0, &p),
        Some(Hang::Stalled {
            loop_index: 1,
            stalled_ns: 501 * MS
        })
    );
}

#[test]
fn silence_is_a_stall_and_reports_of_an_earlier_incarnation_do_not_count() {
    let p = policy();
    let mut l = Liveness::default();
    l.observe(&report(7, &[5]), 7, 100 * MS);
    // The dead predecessor (pid 6) still has samples in the buffer: they are ignored.
    l.observe(&report(6, &[99]), 7, 400 * MS);
    assert!(matches!(
        l.hang(601 * MS, 0, &p),
        Some(Hang::Stalled { loop_index: 0, .. })
    ));
}

#[test]
fn backoff_doubles_and_is_capped() {
    let p = policy();
    let ms: Vec<u64> = (0..6).map(|k| p.backoff_ns(k) / 1_000_000).collect();
    assert_eq!(ms, [50, 100, 200, 300, 300, 300]);
    assert_eq!(p.backoff_ns(usize::MAX), 300_000_000);
}

#[test]
fn intensity_allows_max_restarts_within_the_window_then_refuses() {
    let p = policy();
    let mut i = Intensity::default();
    let s = 1_000_000_000;
    assert!(i.allow(&p, s));
    assert!(i.allow(&p, 2 * s));
    assert!(i.allow(&p, 3 * s));
    assert!(!i.allow(&p, 4 * s), "the fourth within 10 s");
    // The first falls out of the window at 11 s + 1 ns: one more is allowed again.
    assert!(!i.allow(&p, 11 * s));
    assert!(i.allow(&p, 11 * s + 1));
    assert_eq!(i.recent(), 3);
}

#[test]
fn zero_restarts_means_the_first_death_stops_the_stack() {
    let p = RestartPolicy {
        max_restarts: 0,
        ..policy()
    };
    assert!(!Intensity::default().allow(&p, 1));
}
