//! `wing`: a team that attacks down our left wing (+y).
//!
//! * Robot 0 (with two or more robots) keeps goal as `basic`'s goalie does.
//! * The chaser (the field robot nearest the ball, as in `basic`) gets behind the ball and
//!   drives it, not at our goal, but at a point [`LEAD_MM`] ahead of the ball on the wing
//!   line y = [`WING_FRACTION`] × half the field's width (straight ahead when the ball is
//!   already between that line and the wall), until the ball is in our third of the field
//!   (x < −length / 6); from there it drives it at our goal.
//! * The winger (the lowest-numbered other field robot) waits on the wing line
//!   [`WINGER_AHEAD_MM`] ahead of the ball, facing our goal, but never deeper than our
//!   goal area's edge, for the chaser's ball to reach it (then it is the nearest, and chases).
//! * Any other field robot holds its kickoff position, as in `basic`.
//!
//! It sees only ground truth: positions and velocities, never our commands or formation.

use shared_types::{GroundTruth, MAX_TEAM_SIZE};

use super::{go_to_point, kickoff_pose, pose, Opponents, Team};

/// The wing line: this fraction of half the field's width on our left (+y).
pub const WING_FRACTION: f32 = 0.55;
/// How far ahead of the ball (towards our goal) the chaser aims while on the wing.
pub const LEAD_MM: f32 = 450.0;
/// How far ahead of the ball the winger waits.
pub const WINGER_AHEAD_MM: f32 = 350.0;

impl Opponents {
    pub(super) fn wing(&mut self, truth: &GroundTruth, refs: &mut [[f32; 2]; MAX_TEAM_SIZE]) {
        let g = self.geometry;
        let n = self.team_size;
        let ball = [truth.ball.x_mm, truth.ball.y_mm];
        let (first_field, chaser) = self.goalie_and_chaser(truth, refs);
        let wing_y = WING_FRACTION * g.half_width_mm();
        // Our goal line is at −half length; "our third" starts a sixth of the length from
        // the centre.
        let in_our_third = ball[0] < -g.length_mm / 6.0;
        let deepest_x = -g.half_length_mm() + g.goal_area_depth_mm;
        // Between the wing line and the side wall it drives the ball straight along the wall
        // (a point behind the ball on a diagonal there would be out of the field).
        let aim = if in_our_third {
            g.our_goal_mm()
        } else {
            [(ball[0] - LEAD_MM).max(deepest_x), wing_y.max(ball[1])]
        };
        let winger = (first_field..n).find(|&i| i != chaser);
        for (i, (out, r)) in refs
            .iter_mut()
            .zip(truth.theirs.iter())
            .enumerate()
            .take(n)
            .skip(first_field)
        {
            *out = if i == chaser {
                self.chase_to(r, ball, aim)
            } else if Some(i) == winger {
                let x = (ball[0] - WINGER_AHEAD_MM).max(deepest_x);
                go_to_point(
                    pose(r),
                    [x, wing_y],
                    Some(core::f32::consts::PI),
                    &self.go_to,
                )
            } else {
                let home = kickoff_pose(&g, Team::Them, i, false);
                go_to_point(pose(r), [home[0], home[1]], Some(home[2]), &self.go_to)
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::opponents::test_harness::mean_against_still;
    use crate::opponents::OpponentKind;

    /// The ball's mean y while it is in our half, over `seconds` of play against our team
    /// standing still, and the goals `kind` scored.
    fn ball_y_in_our_half(kind: OpponentKind, seed: u64, seconds: u32) -> (f32, u32) {
        mean_against_still(kind, seed, seconds, |world, add| {
            let t = world.truth();
            if t.ball.x_mm < 0.0 {
                add(t.ball.y_mm);
            }
        })
    }

    /// Over ten seeds, a minute each: one minute of one seed swings the mean by hundreds of
    /// mm (seed 5 gives −27 mm, seed 4 +454 against `basic`'s −469; with the opponents
    /// deciding at 60 Hz seed 1 gave −52), and a minute may have no goal (seed 3).
    #[test]
    fn it_attacks_down_our_left_wing_and_scores() {
        let (mut wing_sum, mut basic_sum, mut all_goals) = (0.0, 0.0, 0);
        for seed in 1..=10 {
            let (wing_y, goals) = ball_y_in_our_half(OpponentKind::Wing, seed, 60);
            let (basic_y, _) = ball_y_in_our_half(OpponentKind::Basic, seed, 60);
            println!("seed {seed}: wing {wing_y:.0} mm ({goals} goals), basic {basic_y:.0} mm");
            wing_sum += wing_y;
            basic_sum += basic_y;
            all_goals += goals;
        }
        let (wing_y, basic_y) = (wing_sum / 10.0, basic_sum / 10.0);
        println!("mean: wing {wing_y:.0} mm, basic {basic_y:.0} mm, {all_goals} goals");
        assert!(
            all_goals >= 10,
            "{all_goals} goals against a team that stands still"
        );
        assert!(wing_y > 150.0, "the ball's mean y in our half {wing_y}");
        assert!(wing_y > basic_y + 100.0, "wing {wing_y}, basic {basic_y}");
    }
}
