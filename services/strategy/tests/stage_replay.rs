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

/// Values and their publication times.
type Timed<T> = Vec<(u64, T)>;

/// The scene's side inputs: the game in play, and control's in-play mask (robot 4 out until
/// 1 s), each stamped with its publication time (its id).
fn side_inputs() -> (Timed<GameState>, Timed<ControlStatus>) {
    let game = GameState {
        t_ns: 50 * MS,
        phase: GamePhase::Play as u8,
        ..GameState::default()
    };
    let status = |t_ns, mask| ControlStatus {
        t_ns,
        in_play_mask: mask,
        ..ControlStatus::default()
    };
    (
        vec![(50 * MS, game)],
        vec![
            (50 * MS, status(50 * MS, 0b0_1111)),
            (1000 * MS, status(1000 * MS, 0b1_1111)),
        ],
    )
}

fn stage_on(
    game: Box<dyn runtime::stage::Source<GameState>>,
    control: Box<dyn runtime::stage::Source<ControlStatus>>,
    out: &Captured<TeamCommand>,
) -> StrategyStage {
    let cfg = config();
    let policy = FormationPolicy::fixed(cfg.geometry(), Choice::DEFAULT);
    StrategyStage::new(&cfg, policy, game, control, Box::new(out.clone())).unwrap()
}

#[test]
fn each_wake_up_replayed_on_the_inputs_its_stamps_name_sends_the_same_commands() {
    use runtime::stage::{replay_stamped, replay_wake, Feed};
    use shared_types::Identified;
    let (games, statuses) = side_inputs();
    let first = Captured::default();
    let mut stage = stage_on(
        Box::new(Recorded::new(games.clone())),
        Box::new(Recorded::new(statuses.clone())),
        &first,
    );
    let inputs: Vec<(u64, Detections)> = (0..120).map(detections).collect();
    let (_, stamps) = replay_stamped(spec(&config()), &mut stage, inputs.clone(), 0, 2200 * MS);
    assert_eq!(stamps.len(), 120, "one stamp per decision");
    assert!(stamps.iter().all(|s| s.sent == 1 && s.main.taken == 1));
    assert_eq!(stamps[0].side[0].id, 50 * MS, "the game state in force");
    assert_eq!(
        stamps[119].side[1].id,
        1000 * MS,
        "the newest control status"
    );

    // The same stage, fed only what each stamp names, in a fresh instance.
    let second = Captured::default();
    let (game_feed, control_feed) = (Feed::default(), Feed::default());
    let mut replayed = stage_on(
        Box::new(game_feed.clone()),
        Box::new(control_feed.clone()),
        &second,
    );
    let by_id = |id: u64| {
        inputs
            .iter()
            .map(|(_, d)| *d)
            .find(|d| d.id() == id)
            .unwrap()
    };
    let (mut game_in_force, mut status_in_force) = (0, 0);
    for s in &stamps {
        if s.side[0].id != game_in_force {
            game_in_force = s.side[0].id;
            game_feed.push(games.iter().find(|g| g.1.t_ns == game_in_force).unwrap().1);
        }
        if s.side[1].id != status_in_force {
            status_in_force = s.side[1].id;
            control_feed.push(
                statuses
                    .iter()
                    .find(|c| c.1.t_ns == status_in_force)
                    .unwrap()
                    .1,
            );
        }
        let used = replay_wake(&mut replayed, s, Some((by_id(s.main.id), s.main.skipped)));
        assert_eq!(used, *s, "the replay used what the stamp names");
    }
    assert_eq!(second.items(), first.items());

    // A stage fed another game state (stopped, not in play) diverges: other commands.
    let third = Captured::default();
    let stopped = Feed::default();
    stopped.push(GameState {
        t_ns: 50 * MS,
        phase: GamePhase::Stop as u8,
        ..GameState::default()
    });
    let mut other = stage_on(Box::new(stopped), Box::new(control_feed.clone()), &third);
    for s in &stamps {
        replay_wake(&mut other, s, Some((by_id(s.main.id), s.main.skipped)));
    }
    assert_eq!(third.items().len(), 120);
    assert_ne!(third.items(), first.items());
}
