//! The opposing team's software, computed from ground truth every physics step. It defends
//! the goal at +x and attacks ours at −x. Its wheel references go through the same physics
//! and limits as ours; outside Play it commands zero.
//!
//! * `still`: stands at its kickoff positions (the referee places it there) with zero wheels.
//! * `basic`: stands in for the paper's Lingo opponent, which is not public. A goalie
//!   (robot 0, when the team has two or more robots) follows the ball's y on its goal line;
//!   the field robot nearest the ball chases it and pushes it toward our goal; the others
//!   hold their kickoff positions. All use [`go_to_point`].

use core::f32::consts::{FRAC_PI_2, PI};
use core::fmt;
use core::str::FromStr;

use serde::Deserialize;
use shared_types::{
    FieldGeometry, GamePhase, GroundTruth, TruthRobot, BALL_RADIUS_MM, MAX_TEAM_SIZE,
    MAX_WHEEL_SPEED_MM_S, ROBOT_SIZE_MM, WHEEL_BASE_MM,
};

use crate::physics::{wrap_angle, Team};
use crate::referee::kickoff_pose;

/// Which built-in opponent plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OpponentKind {
    /// Stands still at its kickoff positions.
    Still,
    /// A ball-chasing team with a goalie.
    Basic,
}

impl OpponentKind {
    /// Every kind, in order.
    pub const ALL: [OpponentKind; 2] = [OpponentKind::Still, OpponentKind::Basic];

    /// The config name.
    pub fn name(self) -> &'static str {
        match self {
            OpponentKind::Still => "still",
            OpponentKind::Basic => "basic",
        }
    }
}

impl fmt::Display for OpponentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An opponent name that is not one of [`OpponentKind::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown opponent `{0}`: expected one of still, basic")]
pub struct UnknownOpponent(pub String);

impl FromStr for OpponentKind {
    type Err = UnknownOpponent;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        OpponentKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownOpponent(s.to_string()))
    }
}

/// Gains and limits of [`go_to_point`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoToParams {
    /// Top wheel speed used.
    pub max_speed_mm_s: f32,
    /// Forward speed per mm of distance to the target (slows down on arrival).
    pub k_distance_per_s: f32,
    /// Turn rate per radian of heading error.
    pub k_angle_per_s: f32,
    /// Closer than this, the target is reached.
    pub arrive_mm: f32,
    /// Final-heading tolerance.
    pub heading_tolerance_rad: f32,
    /// Drive backwards when the target is behind.
    pub allow_reverse: bool,
}

impl Default for GoToParams {
    fn default() -> Self {
        GoToParams {
            max_speed_mm_s: 1000.0,
            k_distance_per_s: 5.0,
            k_angle_per_s: 10.0,
            arrive_mm: 12.0,
            heading_tolerance_rad: 0.08,
            allow_reverse: true,
        }
    }
}

/// Wheel references `[left, right]` that drive a differential-drive robot at `pose`
/// (`[x_mm, y_mm, heading_rad]`) to `target`, then turn it to `final_heading` (modulo π when
/// reversing is allowed). Non-finite input gives zero wheels.
pub fn go_to_point(
    pose: [f32; 3],
    target: [f32; 2],
    final_heading: Option<f32>,
    p: &GoToParams,
) -> [f32; 2] {
    let finite = pose.iter().chain(target.iter()).all(|v| v.is_finite())
        && final_heading.is_none_or(|h| h.is_finite());
    if !finite {
        return [0.0; 2];
    }
    let [x, y, heading] = pose;
    let dx = target[0] - x;
    let dy = target[1] - y;
    let dist = (dx * dx + dy * dy).sqrt();
    let wrap = |a: f32| wrap_angle(a as f64) as f32;
    let (v, w) = if dist <= p.arrive_mm {
        match final_heading {
            Some(h) => {
                let mut e = wrap(h - heading);
                if p.allow_reverse {
                    if e > FRAC_PI_2 {
                        e -= PI;
                    } else if e < -FRAC_PI_2 {
                        e += PI;
                    }
                }
                if e.abs() < p.heading_tolerance_rad {
                    (0.0, 0.0)
                } else {
                    (0.0, p.k_angle_per_s * e)
                }
            }
            None => (0.0, 0.0),
        }
    } else {
        let mut a = wrap(dy.atan2(dx) - heading);
        let mut dir = 1.0;
        if p.allow_reverse && a.abs() > FRAC_PI_2 {
            a = wrap(a + PI);
            dir = -1.0;
        }
        let speed = (p.k_distance_per_s * dist).min(p.max_speed_mm_s) * a.cos().max(0.0);
        (dir * speed, p.k_angle_per_s * a)
    };
    let half_base = WHEEL_BASE_MM / 2.0;
    let mut l = v - w * half_base;
    let mut r = v + w * half_base;
    let max = p.max_speed_mm_s.clamp(0.0, MAX_WHEEL_SPEED_MM_S);
    let m = l.abs().max(r.abs());
    if m > max && m > 0.0 {
        l *= max / m;
        r *= max / m;
    }
    [l, r]
}

/// The opposing team.
#[derive(Debug, Clone)]
pub struct Opponents {
    kind: OpponentKind,
    geometry: FieldGeometry,
    team_size: usize,
    chaser: Option<usize>,
    go_to: GoToParams,
}

fn pose(r: &TruthRobot) -> [f32; 3] {
    [r.x_mm, r.y_mm, r.heading_rad]
}

impl Opponents {
    /// The opposing team of `team_size` robots (clamped to 1..=5) on `geometry`.
    pub fn new(kind: OpponentKind, geometry: FieldGeometry, team_size: usize) -> Opponents {
        Opponents {
            kind,
            geometry,
            team_size: team_size.clamp(1, MAX_TEAM_SIZE),
            chaser: None,
            go_to: GoToParams::default(),
        }
    }

    /// Which opponent this is.
    pub fn kind(&self) -> OpponentKind {
        self.kind
    }

    /// The robot currently chasing the ball (`basic` only).
    pub fn chaser(&self) -> Option<usize> {
        self.chaser
    }

    /// Wheel references of the opponents (`truth.theirs` order) for this step.
    pub fn wheel_refs(&mut self, truth: &GroundTruth, phase: GamePhase) -> [[f32; 2]; 5] {
        let mut refs = [[0.0; 2]; MAX_TEAM_SIZE];
        if phase != GamePhase::Play {
            return refs;
        }
        match self.kind {
            OpponentKind::Still => {}
            OpponentKind::Basic => self.basic(truth, &mut refs),
        }
        refs
    }

    fn basic(&mut self, truth: &GroundTruth, refs: &mut [[f32; 2]; MAX_TEAM_SIZE]) {
        let g = self.geometry;
        let n = self.team_size;
        let ball = [truth.ball.x_mm, truth.ball.y_mm];
        let first_field = if n >= 2 { 1 } else { 0 };
        if n >= 2 {
            refs[0] = self.goalie(&truth.theirs[0], truth);
        }
        // The chaser: nearest field robot to the ball, with 40 mm of hysteresis.
        let dist = |i: usize| {
            let r = &truth.theirs[i];
            ((r.x_mm - ball[0]).powi(2) + (r.y_mm - ball[1]).powi(2)).sqrt()
        };
        let mut best = first_field;
        for i in first_field..n {
            if dist(i) < dist(best) {
                best = i;
            }
        }
        let chaser = match self.chaser {
            Some(c) if c >= first_field && c < n && dist(c) <= dist(best) + 40.0 => c,
            _ => best,
        };
        self.chaser = Some(chaser);
        for (i, (out, r)) in refs
            .iter_mut()
            .zip(truth.theirs.iter())
            .enumerate()
            .take(n)
            .skip(first_field)
        {
            *out = if i == chaser {
                self.chase(r, ball)
            } else {
                let home = kickoff_pose(&g, Team::Them, i, false);
                go_to_point(pose(r), [home[0], home[1]], Some(home[2]), &self.go_to)
            };
        }
    }

    fn goalie(&self, r: &TruthRobot, truth: &GroundTruth) -> [f32; 2] {
        let g = &self.geometry;
        let x = g.half_length_mm() - (ROBOT_SIZE_MM / 2.0 + 15.0);
        let reach = (g.goal_width_mm / 2.0 - 20.0).max(0.0);
        let predicted = truth.ball.y_mm + 0.15 * truth.ball.vy_mm_s;
        let y = if predicted.is_finite() {
            predicted.clamp(-reach, reach)
        } else {
            0.0
        };
        go_to_point(pose(r), [x, y], Some(FRAC_PI_2), &self.go_to)
    }

    /// Gets behind the ball on its line to our goal, then drives through it.
    fn chase(&self, r: &TruthRobot, ball: [f32; 2]) -> [f32; 2] {
        let g = &self.geometry;
        let goal = g.our_goal_mm();
        let (mut ux, mut uy) = (goal[0] - ball[0], goal[1] - ball[1]);
        let len = (ux * ux + uy * uy).sqrt();
        if len > 1.0 {
            ux /= len;
            uy /= len;
        } else {
            (ux, uy) = (-1.0, 0.0);
        }
        let (px, py) = (-uy, ux);
        let rel = [r.x_mm - ball[0], r.y_mm - ball[1]];
        let along = rel[0] * ux + rel[1] * uy;
        let lateral = rel[0] * px + rel[1] * py;
        let contact = ROBOT_SIZE_MM / 2.0 + BALL_RADIUS_MM;
        let standoff = contact + 35.0;
        let push_heading = uy.atan2(ux);
        let heading_err = wrap_angle((push_heading - r.heading_rad) as f64).abs() as f32;
        let forward = GoToParams {
            allow_reverse: false,
            ..self.go_to
        };
        if along < -contact + 5.0 && lateral.abs() < 25.0 && heading_err < 0.4 {
            // Behind the ball and facing our goal: push.
            let target = [ball[0] + ux * 200.0, ball[1] + uy * 200.0];
            let push = GoToParams {
                max_speed_mm_s: MAX_WHEEL_SPEED_MM_S,
                k_distance_per_s: 20.0,
                ..forward
            };
            go_to_point(pose(r), target, None, &push)
        } else if along > -contact - 10.0 {
            // Level with or in front of the ball: go round it on the side the robot is on.
            let side = if lateral >= 0.0 { 1.0 } else { -1.0 };
            let target = [
                ball[0] - ux * standoff + px * side * (contact + 60.0),
                ball[1] - uy * standoff + py * side * (contact + 60.0),
            ];
            go_to_point(pose(r), target, None, &self.go_to)
        } else {
            let target = [ball[0] - ux * standoff, ball[1] - uy * standoff];
            go_to_point(pose(r), target, Some(push_heading), &forward)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_names() {
        assert_eq!("still".parse::<OpponentKind>(), Ok(OpponentKind::Still));
        assert_eq!("basic".parse::<OpponentKind>(), Ok(OpponentKind::Basic));
        assert!("Basic".parse::<OpponentKind>().is_err());
        for k in OpponentKind::ALL {
            assert_eq!(k.to_string().parse::<OpponentKind>(), Ok(k));
        }
    }

    #[test]
    fn go_to_point_drives_forward_turns_and_stops() {
        let p = GoToParams::default();
        let [l, r] = go_to_point([0.0, 0.0, 0.0], [500.0, 0.0], None, &p);
        assert!(l > 0.0 && (l - r).abs() < 1e-3);
        let [l, r] = go_to_point([0.0, 0.0, 0.0], [0.0, 500.0], None, &p);
        assert!(r > l, "turns left towards +y");
        let [l, r] = go_to_point([0.0, 0.0, 0.0], [-500.0, 0.0], None, &p);
        assert!(l < 0.0 && r < 0.0, "reverses");
        assert_eq!(
            go_to_point([0.0, 0.0, 0.0], [1.0, 0.0], None, &p),
            [0.0, 0.0]
        );
        assert_eq!(
            go_to_point([f32::NAN, 0.0, 0.0], [1.0, 0.0], None, &p),
            [0.0, 0.0]
        );
        for t in [[3000.0, 10.0], [-3000.0, 5.0], [0.0, -3000.0]] {
            let [l, r] = go_to_point([0.0, 0.0, 1.0], t, Some(2.0), &p);
            assert!(l.abs() <= p.max_speed_mm_s + 1e-3 && r.abs() <= p.max_speed_mm_s + 1e-3);
        }
    }

    #[test]
    fn outside_play_commands_zero() {
        let mut o = Opponents::new(OpponentKind::Basic, FieldGeometry::FIVE_A_SIDE, 5);
        let mut t = GroundTruth {
            team_size: 5,
            ..GroundTruth::default()
        };
        t.ball.x_mm = 300.0;
        for phase in [
            GamePhase::PreGame,
            GamePhase::Kickoff,
            GamePhase::Stop,
            GamePhase::Halt,
        ] {
            assert_eq!(o.wheel_refs(&t, phase), [[0.0; 2]; 5]);
        }
        assert_ne!(o.wheel_refs(&t, GamePhase::Play), [[0.0; 2]; 5]);
    }
}
