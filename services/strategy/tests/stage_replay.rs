//! The strategy stage driven by `runtime::stage::replay` from a recorded input sequence with
//! a mock clock, as it runs in its process on iceoryx2 ports: one team command per detection
//! message, stamped on the mock clock, the same commands on every replay, and the game state
//! and control's in-play mask read as they were published by each wake-up.

use runtime::config::StackConfig;
use runtime::stage::{replay, Captured, Recorded};
use shared_types::{
    ControlStatus, Detections, GamePhase, GameState, Role, TeamCommand, MAX_TEAM_SIZE,
};
use strategy::learned::{Choice, FormationPolicy};
use strategy::service::{spec, StrategyStage};

const MS: u64 = 1_000_000;

fn config() -> StackConfig {
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/stack.toml");
    StackConfig::load(&file).unwrap()
}

/// Frame `k` of a scene: the ball rolling towards the opponents' goal, our robots spread out.
fn detections(k: u64) -> (u64, Detections) {
    let t_ns = 100 * MS + k * 16_667_000;
    let mut d = Detections {
        calibrated: 1,
        ..Detections::default()
    };
    d.stamp.frame_no = k + 1;
    d.stamp.capture_ns = t_ns - 2 * MS;
    d.stamp.publish_ns = t_ns;
    d.ball.x_mm = -300.0 + 4.0 * k as f32;
    d.ball.y_mm = 100.0;
    d.ball.vx_mm_s = 240.0;
    d.ball.valid = 1;
    for i in 0..MAX_TEAM_SIZE {
        d.ours[i].x_mm = -900.0 + 200.0 * i as f32;
        d.ours[i].y_mm = -400.0 + 200.0 * i as f32;
        d.ours[i].id = i as u8;
        d.ours[i].valid = 1;
    }
    (t_ns, d)
}

/// Replays 120 frames; returns the commands sent.
fn run_once() -> Vec<TeamCommand> {
    let cfg = config();
    let policy = FormationPolicy::fixed(cfg.geometry(), Choice::DEFAULT);
    let game = GameState {
        phase: GamePhase::Play as u8,
        ..GameState::default()
    };
    // Control says robot 4 is out of play until 1 s.
    let status = |mask| ControlStatus {
        in_play_mask: mask,
        ..ControlStatus::default()
    };
    let out = Captured::default();
    let mut stage = StrategyStage::new(
        &cfg,
        policy,
        Box::new(Recorded::new(vec![(0, game)])),
        Box::new(Recorded::new(vec![
            (0, status(0b0_1111)),
            (1000 * MS, status(0b1_1111)),
        ])),
        Box::new(out.clone()),
    )
    .unwrap();
    let inputs: Vec<(u64, Detections)> = (0..120).map(detections).collect();
    let report = replay(spec(&cfg), &mut stage, inputs, 0, 2200 * MS);
    assert_eq!(report.commands, 120);
    assert_eq!(report.detections_skipped, 0);
    out.items()
}

#[test]
fn a_recorded_sequence_gives_one_command_per_frame_on_the_mock_clock_every_time() {
    let commands = run_once();
    assert_eq!(commands.len(), 120);
    for (k, c) in commands.iter().enumerate() {
        let (t, d) = detections(k as u64);
        assert_eq!(c.stamp.frame_no, d.stamp.frame_no);
        assert_eq!(c.stamp.capture_ns, d.stamp.capture_ns);
        // Received and published at the wake-up, on the mock clock.
        assert_eq!((c.stamp.recv_ns, c.stamp.publish_ns), (t, t));
        // Robot 4 is left out while control says it is not in play.
        let in_play = t >= 1000 * MS;
        assert_eq!(c.robots[4].active == 1, in_play, "frame {k}");
        assert!(c.robots[..4].iter().all(|r| r.active == 1));
        let attackers = c
            .robots
            .iter()
            .filter(|r| r.active == 1 && r.role == Role::Attacker as u8)
            .count();
        assert_eq!(attackers, 1, "frame {k}: one attacker in play");
    }
    assert_eq!(run_once(), commands, "a replay is deterministic");
}
