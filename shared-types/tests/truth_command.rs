//! The ground truth's per-robot command byte round-trips, and only a non-stop command issued in
//! Strategy mode counts as playing.

use shared_types::{ControlMode, TruthCommand};

#[test]
fn every_command_byte_round_trips() {
    let modes = [
        None,
        Some(ControlMode::Connecting),
        Some(ControlMode::Strategy),
        Some(ControlMode::Safe),
        Some(ControlMode::Stopped),
        Some(ControlMode::EStop),
    ];
    for mode in modes {
        for stop in [false, true] {
            let c = TruthCommand {
                in_force: true,
                stop,
                mode,
            };
            assert_eq!(TruthCommand::from_u8(c.to_u8()), c);
            assert_ne!(c.to_u8() & TruthCommand::IN_FORCE, 0);
        }
    }
    assert_eq!(TruthCommand::default().to_u8(), 0);
    assert_eq!(TruthCommand::from_u8(0), TruthCommand::default());
}

#[test]
fn only_a_non_stop_strategy_command_in_force_plays() {
    let plays = |in_force, stop, mode| {
        TruthCommand {
            in_force,
            stop,
            mode,
        }
        .plays()
    };
    assert!(plays(true, false, Some(ControlMode::Strategy)));
    assert!(!plays(true, true, Some(ControlMode::Strategy)), "a stop");
    assert!(
        !plays(true, false, Some(ControlMode::Safe)),
        "control's own"
    );
    assert!(!plays(true, false, None), "no command from control");
    assert!(!plays(false, false, Some(ControlMode::Strategy)), "ran out");
}
