//! Constructed streams, each with the verdict it must give.

use super::*;
use shared_types::{ControlMode, ControlStatus, SimTelemetry};
use std::path::Path;

const MS: u64 = 1_000_000;
const IDS: [u8; 5] = [0, 1, 2, 3, 4];
/// Frames every 16 ms; strategy is killed at 1000 ms.
const FRAME_MS: u64 = 16;
const KILL_MS: u64 = 1000;

fn limits() -> Limits {
    Limits {
        stale_drive_ms: 61.0,
        estop_stop_ms: 31.7,
        status_gap_ms: 20.0,
        hang_timeout_ms: 500.0,
        replace_ms: 2500.0,
    }
}

fn scenario(text: &str) -> Scenario {
    Scenario::parse(Path::new("t.toml"), text, &IDS).unwrap()
}

fn kill_strategy() -> Scenario {
    scenario("[[fault]]\nkind = \"kill\"\ntarget = \"strategy\"\n")
}

/// How robot `id` is commanded in the frame captured at `t_ms`.
#[derive(Clone, Copy)]
enum Cmd {
    /// Plays on the previous frame's command.
    Plays,
    /// Plays on the command of the frame captured at this time.
    PlaysOn(u64),
    /// A stop from control in this mode, computed from the previous frame.
    Stop(ControlMode),
    /// A non-stop command in this mode (not Strategy), from the previous frame.
    Drive(ControlMode),
}

fn frame_no(t_ms: u64) -> u64 {
    t_ms / FRAME_MS + 1
}

fn truth(t_ms: u64, cmd: impl Fn(u8) -> Cmd) -> Stamped {
    let mut t = GroundTruth {
        frame_no: frame_no(t_ms),
        capture_ns: t_ms * MS,
        team_size: 5,
        ..GroundTruth::default()
    };
    for id in IDS {
        let i = usize::from(id);
        let (c, from_ms, wheels) = match cmd(id) {
            Cmd::Plays => (
                TruthCommand {
                    in_force: true,
                    stop: false,
                    mode: Some(ControlMode::Strategy),
                },
                t_ms.saturating_sub(FRAME_MS),
                300.0,
            ),
            Cmd::PlaysOn(ms) => (
                TruthCommand {
                    in_force: true,
                    stop: false,
                    mode: Some(ControlMode::Strategy),
                },
                ms,
                300.0,
            ),
            Cmd::Stop(m) => (
                TruthCommand {
                    in_force: true,
                    stop: true,
                    mode: Some(m),
                },
                t_ms.saturating_sub(FRAME_MS),
                0.0,
            ),
            Cmd::Drive(m) => (
                TruthCommand {
                    in_force: true,
                    stop: false,
                    mode: Some(m),
                },
                t_ms.saturating_sub(FRAME_MS),
                300.0,
            ),
        };
        t.command[i] = c.to_u8();
        t.ours[i].command_frame_no = frame_no(from_ms) as u32;
        t.ours[i].left_ref_mm_s = wheels;
        t.ours[i].right_ref_mm_s = wheels;
    }
    Stamped {
        t_ns: t.capture_ns,
        obs: Obs::Truth(t),
    }
}

fn control(t_ms: u64, mode: ControlMode) -> Stamped {
    Stamped {
        t_ns: t_ms * MS,
        obs: Obs::Control(ControlStatus {
            t_ns: t_ms * MS,
            mode: mode as u8,
            link_up_mask: 0b11111,
            ..ControlStatus::default()
        }),
    }
}

fn progress(t_ms: u64, pid: u32) -> Stamped {
    Stamped {
        t_ns: t_ms * MS,
        obs: Obs::Progress {
            service: "strategy".into(),
            pid,
        },
    }
}

/// Strategy (pid 42) killed at 1 s and back (pid 43) at 1.3 s; control's mode over time
/// and each robot's command from `cmd(t_ms, id)`; frames until 3 s. Until control takes
/// over at 1.05 s the robots drive on strategy's last command, computed before the kill.
fn stream(mode: impl Fn(u64) -> ControlMode, cmd: impl Fn(u64, u8) -> Cmd) -> Record {
    let sc = kill_strategy();
    let mut obs = vec![progress(0, 42)];
    for t in (0..3000).step_by(FRAME_MS as usize) {
        obs.push(control(t, mode(t)));
        obs.push(truth(t, |id| {
            if (KILL_MS..1050).contains(&t) {
                Cmd::PlaysOn(976)
            } else {
                cmd(t, id)
            }
        }));
        if t >= 1300 {
            obs.push(progress(t, 43));
        }
    }
    obs.sort_by_key(|s| s.t_ns);
    Record {
        injections: vec![Injection {
            fault: sc.faults[0].clone(),
            injected_ns: KILL_MS * MS,
            end_ns: KILL_MS * MS,
            pids: vec![42],
            error: None,
        }],
        obs,
        ..Record::default()
    }
}

fn verdict(rec: &Record) -> Verdict {
    grade(&kill_strategy(), rec, &IDS, &limits())
}

/// Control takes over at 1.05 s, hands back at 1.4 s (when `handback`).
fn mode(handback: bool) -> impl Fn(u64) -> ControlMode {
    move |t| {
        if !(1050..1400).contains(&t) && (t < 1050 || handback) {
            ControlMode::Strategy
        } else {
            ControlMode::Safe
        }
    }
}

#[test]
fn a_genuine_recovery_passes() {
    let rec = stream(mode(true), |t, _| {
        if (1050..1400).contains(&t) {
            Cmd::Stop(ControlMode::Safe)
        } else {
            Cmd::Plays
        }
    });
    let v = verdict(&rec);
    assert!(v.passed, "{:?}", v.why_failed);
    assert_eq!((v.injected, v.detected, v.recovered), (1, 1, 1));
    // Detected by control's takeover (its first status at or after 1.05 s).
    assert_eq!(v.detect_ms.max, Some(56.0));
    // The first frame at or after 1.4 s whose robots play on commands from after 1 s.
    assert_eq!(v.recover_ms.max, Some(408.0));
}

#[test]
fn a_control_that_never_hands_back_fails_with_no_hand_back() {
    let rec = stream(mode(false), |t, _| {
        if t >= 1050 {
            Cmd::Stop(ControlMode::Safe)
        } else {
            Cmd::Plays
        }
    });
    let v = verdict(&rec);
    assert!(!v.passed);
    assert_eq!(v.recovered, 0);
    assert!(
        v.why_failed.iter().any(|w| w.contains("no hand-back")),
        "{:?}",
        v.why_failed
    );
}

#[test]
fn four_of_five_robots_back_fails() {
    let rec = stream(mode(true), |t, id| {
        if (1050..1400).contains(&t) || (t >= 1400 && id == 4) {
            Cmd::Stop(ControlMode::Safe)
        } else {
            Cmd::Plays
        }
    });
    let v = verdict(&rec);
    assert!(!v.passed);
    assert_eq!(v.recovered, 0);
    assert!(
        v.why_failed
            .iter()
            .any(|w| w.contains("4 of 5 robots played again") && w.contains("robot 4")),
        "{:?}",
        v.why_failed
    );
}

#[test]
fn a_robot_driving_on_a_stale_command_fails() {
    // Robot 2 keeps a command computed before the kill: fresh stamps elsewhere do not help.
    let rec = stream(mode(true), |t, id| match (t, id) {
        (t, 2) if t >= 1000 => Cmd::PlaysOn(984),
        (t, _) if (1050..1400).contains(&t) => Cmd::Stop(ControlMode::Safe),
        _ => Cmd::Plays,
    });
    let v = verdict(&rec);
    assert!(!v.passed);
    assert!(
        v.why_failed
            .iter()
            .any(|w| w.contains("robot 2 drives on a command from a frame captured")),
        "{:?}",
        v.why_failed
    );
}

#[test]
fn a_stop_is_not_driving_even_with_a_fresh_stamp_and_strategy_mode() {
    // The old grader's hole: control's stops carry the newest team command's frame, so a
    // robot held stopped looked recovered.
    let rec = stream(mode(true), |t, _| {
        if t >= 1050 {
            Cmd::Stop(ControlMode::Strategy)
        } else {
            Cmd::Plays
        }
    });
    let v = verdict(&rec);
    assert!(!v.passed);
    assert!(
        v.why_failed.iter().any(|w| w.contains("held by a stop")),
        "{:?}",
        v.why_failed
    );
    // Nor is a non-stop command control issued in another mode.
    let rec = stream(mode(true), |t, _| {
        if t >= 1050 {
            Cmd::Drive(ControlMode::Safe)
        } else {
            Cmd::Plays
        }
    });
    assert!(!verdict(&rec).passed);
}

#[test]
fn the_runners_own_kill_is_not_a_detection() {
    // Nothing the stack published reacts: no takeover, no new process.
    let mut rec = stream(|_| ControlMode::Strategy, |_, _| Cmd::Plays);
    rec.obs
        .retain(|s| !matches!(&s.obs, Obs::Progress { pid: 43, .. }));
    let v = verdict(&rec);
    assert_eq!(v.detected, 0);
    assert!(!v.passed);
}

#[test]
fn a_scenario_that_starts_unsteady_fails_with_that_reason() {
    let rec = Record {
        not_steady: Some("control is in safe".into()),
        ..Record::default()
    };
    let v = verdict(&rec);
    assert!(!v.passed);
    assert_eq!(
        v.why_failed,
        ["the stack was not in steady play before it: control is in safe"]
    );
}

#[test]
fn a_robot_that_moves_while_the_stop_is_latched_fails_and_a_hold_passes() {
    let sc = scenario(
            "[[fault]]\nkind = \"estop\"\ntarget = \"stack\"\n\n[[fault]]\nat_s = 1\nkind = \"kill\"\ntarget = \"control\"\n\n[[fault]]\nat_s = 2\nkind = \"estop-release\"\ntarget = \"stack\"\n",
        );
    let build = |moves_at: Option<u64>| {
        let mut obs = vec![Stamped {
            t_ns: 0,
            obs: Obs::Progress {
                service: "control".into(),
                pid: 7,
            },
        }];
        for t in (0..4000).step_by(FRAME_MS as usize) {
            let latched = (1000..3000).contains(&t);
            obs.push(Stamped {
                t_ns: t * MS,
                obs: Obs::Control(ControlStatus {
                    t_ns: t * MS,
                    mode: if latched {
                        ControlMode::EStop
                    } else {
                        ControlMode::Strategy
                    } as u8,
                    estop_latched: latched as u8,
                    ..ControlStatus::default()
                }),
            });
            obs.push(truth(t, |_| {
                if latched && moves_at != Some(t) {
                    Cmd::Stop(ControlMode::EStop)
                } else {
                    Cmd::Plays
                }
            }));
            if t >= 2100 {
                obs.push(Stamped {
                    t_ns: t * MS,
                    obs: Obs::Progress {
                        service: "control".into(),
                        pid: 8,
                    },
                });
            }
        }
        obs.sort_by_key(|s| s.t_ns);
        let inj = |k: usize, at_ms: u64, pids: Vec<u32>| Injection {
            fault: sc.faults[k].clone(),
            injected_ns: at_ms * MS,
            end_ns: at_ms * MS,
            pids,
            error: None,
        };
        Record {
            injections: vec![
                inj(0, 990, vec![]),
                inj(1, 2000, vec![7]),
                inj(2, 3000, vec![]),
            ],
            obs,
            ..Record::default()
        }
    };
    let held = grade(&sc, &build(None), &IDS, &limits());
    assert!(held.passed, "{:?}", held.why_failed);
    assert_eq!(held.recovered, 3);
    assert_eq!(held.estop_stop_ms.max, Some(18.0));
    // A robot standing still on strategy's command is not stopped yet: the stop counts
    // from the frame in which every robot is held by a stop.
    let mut still = build(None);
    for s in &mut still.obs {
        if let Obs::Truth(t) = &mut s.obs {
            if t.capture_ns == 1008 * MS {
                t.command[2] = TruthCommand {
                    in_force: true,
                    stop: false,
                    mode: Some(ControlMode::Strategy),
                }
                .to_u8();
            }
        }
    }
    let v = grade(&sc, &still, &IDS, &limits());
    assert_eq!(v.estop_stop_ms.max, Some(34.0));
    assert_eq!(
        v.why_failed,
        ["every robot stopped 34.0 ms after the emergency stop (limit 31.7 ms)"]
    );
    let moved = grade(&sc, &build(Some(2496)), &IDS, &limits());
    assert!(!moved.passed);
    assert!(
        moved
            .why_failed
            .iter()
            .any(|w| w.contains("moved while the emergency stop was latched")),
        "{:?}",
        moved.why_failed
    );
}

#[test]
fn a_stalled_transmitter_is_detected_by_its_robots_watchdog_stop() {
    let sc = scenario("[[fault]]\nkind = \"stall\"\ntarget = \"srp-tx-1\"\nduration_s = 2.0\n");
    let obs = (0..20u64)
        .map(|k| {
            let mut t = SimTelemetry {
                t_ns: k * 100 * MS,
                ..SimTelemetry::default()
            };
            // Robot 1's command runs out 60 ms after the stall at 1 s.
            t.firmware[1].watchdog_stops = u64::from(k >= 11);
            // Robot 2's counter moves too, but it is not the stalled transmitter's robot.
            t.firmware[2].watchdog_stops = u64::from(k >= 10);
            Stamped {
                t_ns: t.t_ns,
                obs: Obs::Telemetry(t),
            }
        })
        .collect();
    let rec = Record {
        injections: vec![Injection {
            fault: sc.faults[0].clone(),
            injected_ns: 1000 * MS,
            end_ns: 1500 * MS,
            pids: vec![5],
            error: None,
        }],
        obs,
        ..Record::default()
    };
    assert_eq!(
        outcome(&rec, 0, &IDS, &limits()).detected_ns,
        Some(1100 * MS)
    );
}

#[test]
fn a_killed_control_is_detected_by_the_gap_in_its_status() {
    let sc = scenario("[[fault]]\nkind = \"kill\"\ntarget = \"control\"\n");
    let mut obs: Vec<Stamped> = (0..=200u64)
        .map(|k| control(k * 5, ControlMode::Strategy))
        .collect();
    // Silence after 1 s; the next thing anyone publishes is ground truth at 1.03 s.
    obs.push(truth(1030, |_| Cmd::PlaysOn(976)));
    obs.push(Stamped {
        t_ns: 1120 * MS,
        obs: Obs::Progress {
            service: "control".into(),
            pid: 9,
        },
    });
    let rec = Record {
        injections: vec![Injection {
            fault: sc.faults[0].clone(),
            injected_ns: 1000 * MS,
            end_ns: 1000 * MS,
            pids: vec![8],
            error: None,
        }],
        obs,
        ..Record::default()
    };
    // The last status at 1000 ms, four ticks of silence.
    assert_eq!(
        outcome(&rec, 0, &IDS, &limits()).detected_ns,
        Some(1020 * MS)
    );
}

/// The referee's phase over `[from_ms, to_ms)`, and play after it, as field-sim publishes it
/// (every 10 ms).
fn referee(rec: &mut Record, from_ms: u64, to_ms: u64) {
    for t in (0..3000).step_by(10) {
        let phase = if (from_ms..to_ms).contains(&t) {
            shared_types::GamePhase::Stop
        } else {
            shared_types::GamePhase::Play
        };
        rec.obs.push(Stamped {
            t_ns: t * MS,
            obs: Obs::Game { phase: phase as u8 },
        });
    }
    rec.obs.sort_by_key(|s| s.t_ns);
}

#[test]
fn the_time_the_referee_holds_play_is_not_the_recoverys() {
    // A goal during the recovery: the referee stops play until 1.9 s and control stops every
    // robot meanwhile. Seen in CI: link-drop "recovered" in 1192 ms, over its 1000 ms limit,
    // with every robot held by the referee's stop.
    let held_until = |until: u64| {
        move |t: u64, _| {
            if (1050..until).contains(&t) {
                Cmd::Stop(ControlMode::Stopped)
            } else {
                Cmd::Plays
            }
        }
    };
    let rec = stream(mode(true), held_until(1900));
    let without = verdict(&rec).recover_ms.max.unwrap();
    assert!(without > 900.0, "{without}");
    let mut rec = stream(mode(true), held_until(1900));
    referee(&mut rec, 1040, 1900);
    let v = verdict(&rec);
    assert!(v.passed, "{:?}", v.why_failed);
    // The referee held play from 1.04 s to 1.9 s: 860 ms less.
    assert_eq!(v.recover_ms.max, Some(without - 860.0));
    // A stack that never plays again has not recovered, however long the referee held play.
    let mut rec = stream(mode(true), held_until(3000));
    referee(&mut rec, 1040, 1900);
    let v = verdict(&rec);
    assert!(!v.passed);
    assert!(
        v.why_failed.iter().any(|w| w.contains("held by a stop")),
        "{:?}",
        v.why_failed
    );
}
