//! `mirror`: our own team as the opponent — the strategy library's task assignment and
//! behaviours ([`strategy::Strategy`]) with the fixed built-in choice (normal formation,
//! middle defender), playing the other way.
//!
//! It sees the ground truth mirrored ([`mirrored`]: x → −x, headings mirrored, left and
//! right wheels swapped, the teams swapped), exactly and without delay, as the other
//! built-in teams do: positions and velocities only, never our commands or our formation.
//! It decides when it is called (at the camera rate, [`super::Paced`]); its wheel commands
//! go through control's speed and acceleration limits (`control::limit_speed`,
//! `control::limit_accel`, with the limits of `config/stack.toml`) and are mirrored back
//! (left and right swapped).

use shared_types::{
    wrap_angle_f32, DetectedBall, DetectedRobot, Detections, GamePhase, GameState, GroundTruth,
    HopStamp, TruthRobot, MAX_TEAM_SIZE, MAX_WHEEL_SPEED_MM_S, WHEEL_BASE_MM,
};
use strategy::{Strategy, StrategyConfig};

use super::Opponents;

/// control's `max_accel_mm_s2` in `config/stack.toml` (a test checks they agree).
pub const MAX_ACCEL_MM_S2: f32 = 10_000.0;

/// The ground truth as the other team sees it: x → −x, headings mirrored, left and right
/// wheels swapped, teams swapped. Mirroring twice gives the truth back.
pub fn mirrored(t: &GroundTruth) -> GroundTruth {
    let m = |r: &TruthRobot| TruthRobot {
        x_mm: -r.x_mm,
        y_mm: r.y_mm,
        heading_rad: wrap_angle_f32(core::f32::consts::PI - r.heading_rad),
        left_mm_s: r.right_mm_s,
        right_mm_s: r.left_mm_s,
        left_ref_mm_s: r.right_ref_mm_s,
        right_ref_mm_s: r.left_ref_mm_s,
        command_frame_no: r.command_frame_no,
    };
    let mut out = *t;
    out.ball.x_mm = -t.ball.x_mm;
    out.ball.vx_mm_s = -t.ball.vx_mm_s;
    for i in 0..MAX_TEAM_SIZE {
        out.ours[i] = m(&t.theirs[i]);
        out.theirs[i] = m(&t.ours[i]);
    }
    out
}

/// What a perfect camera and tracker would report of `r`: its pose, and its velocity from
/// its wheel speeds.
fn seen(r: &TruthRobot, id: u8) -> DetectedRobot {
    let speed = (r.left_mm_s + r.right_mm_s) / 2.0;
    let (s, c) = r.heading_rad.sin_cos();
    DetectedRobot {
        x_mm: r.x_mm,
        y_mm: r.y_mm,
        heading_rad: r.heading_rad,
        vx_mm_s: speed * c,
        vy_mm_s: speed * s,
        omega_rad_s: (r.right_mm_s - r.left_mm_s) / WHEEL_BASE_MM,
        id,
        valid: 1,
        frames_unseen: 0,
        _reserved: 0,
    }
}

/// The mirror team's state between steps.
#[derive(Debug, Clone)]
pub(super) struct MirrorTeam {
    strategy: Strategy,
    last_ns: Option<u64>,
    frame_no: u64,
    /// Its wheel commands in its own (mirrored) view, as last sent.
    sent: [[f32; 2]; MAX_TEAM_SIZE],
}

impl MirrorTeam {
    pub(super) fn new(geometry: shared_types::FieldGeometry, team_size: usize) -> MirrorTeam {
        MirrorTeam {
            strategy: Strategy::new(StrategyConfig {
                geometry,
                team_size,
                max_speed_mm_s: MAX_WHEEL_SPEED_MM_S,
            }),
            last_ns: None,
            frame_no: 0,
            sent: [[0.0; 2]; MAX_TEAM_SIZE],
        }
    }

    /// Decides at `truth.sim_time_ns`.
    fn step(&mut self, truth: &GroundTruth, team_size: usize) {
        let now = truth.sim_time_ns;
        self.frame_no += 1;
        let view = mirrored(truth);
        let mut det = Detections {
            stamp: HopStamp {
                frame_no: self.frame_no,
                capture_ns: now,
                ..HopStamp::default()
            },
            ball: DetectedBall {
                x_mm: view.ball.x_mm,
                y_mm: view.ball.y_mm,
                vx_mm_s: view.ball.vx_mm_s,
                vy_mm_s: view.ball.vy_mm_s,
                valid: 1,
                ..DetectedBall::default()
            },
            calibrated: 1,
            ..Detections::default()
        };
        for i in 0..team_size {
            det.ours[i] = seen(&view.ours[i], i as u8);
            det.theirs[i] = seen(&view.theirs[i], i as u8);
        }
        let game = GameState {
            t_ns: now,
            phase: GamePhase::Play as u8,
            ..GameState::default()
        };
        let mask = ((1u16 << team_size) - 1) as u8;
        let cmd = self.strategy.decide(&det, &game, mask);
        let dt_s = self
            .last_ns
            .map_or(0.1, |t| ((now - t) as f32 * 1e-9).min(0.1));
        self.last_ns = Some(now);
        for (sent, w) in self.sent.iter_mut().zip(cmd.robots.iter()).take(team_size) {
            let target = if w.active == 1 {
                [w.left_mm_s, w.right_mm_s]
            } else {
                [0.0; 2]
            };
            let target = control::limit_speed(target, MAX_WHEEL_SPEED_MM_S);
            *sent = control::limit_accel(*sent, target, MAX_ACCEL_MM_S2 * dt_s);
        }
    }
}

impl Opponents {
    pub(super) fn mirror(&mut self, truth: &GroundTruth, refs: &mut [[f32; 2]; MAX_TEAM_SIZE]) {
        let n = self.team_size;
        let Some(team) = self.mirror.as_mut() else {
            return;
        };
        team.step(truth, n);
        for (out, w) in refs.iter_mut().zip(team.sent.iter()).take(n) {
            // Its left wheel is our right, seen from our side.
            *out = [w[1], w[0]];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::opponents::test_harness::against_still;
    use crate::opponents::OpponentKind;

    #[test]
    fn mirroring_twice_is_the_identity() {
        let mut t = GroundTruth {
            team_size: 5,
            ..GroundTruth::default()
        };
        t.ball.x_mm = 120.0;
        t.ball.vx_mm_s = -300.0;
        t.ours[2] = TruthRobot {
            x_mm: -400.0,
            y_mm: 250.0,
            heading_rad: 0.3,
            left_mm_s: 100.0,
            right_mm_s: 200.0,
            ..TruthRobot::default()
        };
        let m = mirrored(&t);
        assert_eq!(m.theirs[2].x_mm, 400.0);
        assert_eq!(m.theirs[2].left_mm_s, 200.0);
        assert!((m.theirs[2].heading_rad - (core::f32::consts::PI - 0.3)).abs() < 1e-6);
        assert_eq!(m.ball.x_mm, -120.0);
        let back = mirrored(&m);
        assert_eq!(back.ours[2].x_mm, t.ours[2].x_mm);
        assert!((back.ours[2].heading_rad - 0.3).abs() < 1e-6);
        assert_eq!(back.ball, t.ball);
    }

    #[test]
    fn its_limits_are_controls() {
        let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/stack.toml");
        let text = std::fs::read_to_string(file).unwrap();
        let c = runtime::config::StackConfig::parse(std::path::Path::new(file), &text).unwrap();
        assert_eq!(c.control.max_accel_mm_s2, MAX_ACCEL_MM_S2);
        assert_eq!(c.control.max_speed_mm_s, MAX_WHEEL_SPEED_MM_S);
    }

    #[test]
    fn our_own_team_scores_the_other_way() {
        // Our strategy, mirrored, attacks our goal: against a team that stands still it
        // scores, as `basic` does.
        let goals: u32 = [1, 2]
            .iter()
            .map(|&s| against_still(OpponentKind::Mirror, s, 40, |_| {}))
            .sum();
        assert!(goals >= 2, "{goals} goals in 2 x 40 s");
    }
}
