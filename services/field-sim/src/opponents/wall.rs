//! `wall`: a team that parks in front of its own goal and never attacks.
//!
//! * Robot 0 (with two or more robots) keeps goal as `basic`'s goalie does.
//! * The chaser (the field robot nearest the ball, as in `basic`) goes for the ball only
//!   while it is in the team's own half (x > 0), and then clears it: it drives the ball
//!   towards our half along the ball's side of the field ([`clearance_aim`]), never at our
//!   goal. While the ball is in our half it waits on the line x = [`SCREEN_FRACTION`] × half
//!   the length, level with the ball.
//! * Every other field robot stands in a wall [`WALL_GAP_MM`] in front of the goal area,
//!   side by side [`WALL_SPACING_MM`] apart, centred where the line from the ball to the
//!   goal's centre crosses the wall's line, and facing along it so that it slides sideways
//!   to follow the ball. The robots keep their order across the field (lowest y takes the
//!   lowest place), so they never cross each other.
//!
//! It sees only ground truth: positions and velocities, never our commands or formation.

use core::f32::consts::FRAC_PI_2;

use shared_types::{FieldGeometry, GroundTruth, MAX_TEAM_SIZE, ROBOT_SIZE_MM};

use super::{go_to_point, pose, Opponents};

/// The wall's robots' centres stand this far in front of the goal area's edge.
pub const WALL_GAP_MM: f32 = 80.0;
/// Centre to centre along the wall.
pub const WALL_SPACING_MM: f32 = ROBOT_SIZE_MM + 20.0;
/// Where the chaser waits while the ball is in our half, as a fraction of the half length.
pub const SCREEN_FRACTION: f32 = 0.3;

/// Where the chaser drives the ball: into our half, a wall margin from the side wall on
/// the ball's side (a clearance, not a shot).
pub fn clearance_aim(g: &FieldGeometry, ball: [f32; 2]) -> [f32; 2] {
    let side = if ball[1] >= 0.0 { 1.0 } else { -1.0 };
    [
        -0.5 * g.half_length_mm(),
        side * (g.half_width_mm() - ROBOT_SIZE_MM),
    ]
}

/// The wall's line (x) and its centre (y) for the ball at `ball`: where the line from the
/// ball to the goal's centre crosses it, kept within the goal area's width.
pub fn wall_centre(g: &FieldGeometry, ball: [f32; 2]) -> [f32; 2] {
    let goal_x = g.half_length_mm();
    let x = goal_x - g.goal_area_depth_mm - WALL_GAP_MM;
    let reach = (g.goal_area_width_mm / 2.0 - ROBOT_SIZE_MM).max(0.0);
    let dx = goal_x - ball[0];
    let y = if dx > goal_x - x {
        ball[1] * (goal_x - x) / dx
    } else {
        ball[1]
    };
    let y = if y.is_finite() { y } else { 0.0 };
    [x, y.clamp(-reach, reach)]
}

impl Opponents {
    pub(super) fn wall(&mut self, truth: &GroundTruth, refs: &mut [[f32; 2]; MAX_TEAM_SIZE]) {
        let g = self.geometry;
        let n = self.team_size;
        let ball = [truth.ball.x_mm, truth.ball.y_mm];
        let (first_field, chaser) = self.goalie_and_chaser(truth, refs);
        let r = &truth.theirs[chaser];
        refs[chaser] = if ball[0] > 0.0 {
            self.chase_to(r, ball, clearance_aim(&g, ball))
        } else {
            let x = SCREEN_FRACTION * g.half_length_mm();
            go_to_point(pose(r), [x, ball[1]], Some(FRAC_PI_2), &self.go_to)
        };
        // The wall: the other field robots, ordered by y.
        let mut wall = [0usize; MAX_TEAM_SIZE];
        let mut k = 0;
        for i in (first_field..n).filter(|&i| i != chaser) {
            wall[k] = i;
            k += 1;
        }
        let wall = &mut wall[..k];
        wall.sort_unstable_by(|&a, &b| truth.theirs[a].y_mm.total_cmp(&truth.theirs[b].y_mm));
        let [x, centre] = wall_centre(&g, ball);
        for (place, &i) in wall.iter().enumerate() {
            let y = centre + (place as f32 - (k as f32 - 1.0) / 2.0) * WALL_SPACING_MM;
            refs[i] = go_to_point(pose(&truth.theirs[i]), [x, y], Some(FRAC_PI_2), &self.go_to);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::opponents::test_harness::against_still;
    use crate::opponents::OpponentKind;

    /// Over `seconds` of play against our team standing still: the mean distance of the
    /// opponents' field robots other than the chaser from their goal's centre, and the
    /// fraction of steps with the ball in our half.
    fn depth(kind: OpponentKind, seed: u64, seconds: u32) -> (f32, f32) {
        let goal = FieldGeometry::FIVE_A_SIDE.their_goal_mm();
        let (mut sum, mut count, mut ours, mut steps) = (0.0f64, 0u64, 0u64, 0u64);
        against_still(kind, seed, seconds, |world| {
            let t = world.truth();
            let chaser = world.opponents().chaser();
            for (i, r) in t.theirs.iter().enumerate().skip(1) {
                if Some(i) != chaser {
                    sum += f64::from((r.x_mm - goal[0]).hypot(r.y_mm - goal[1]));
                    count += 1;
                }
            }
            steps += 1;
            ours += u64::from(t.ball.x_mm < 0.0);
        });
        (
            (sum / count.max(1) as f64) as f32,
            ours as f32 / steps.max(1) as f32,
        )
    }

    #[test]
    fn it_stands_in_front_of_its_goal_and_clears_the_ball_into_our_half() {
        for seed in [1, 2] {
            let (wall_d, wall_ours) = depth(OpponentKind::Wall, seed, 40);
            let (basic_d, _) = depth(OpponentKind::Basic, seed, 40);
            println!(
                "seed {seed}: wall robots {wall_d:.0} mm from their goal (basic {basic_d:.0}), \
                 ball in our half {:.0} % of play",
                100.0 * wall_ours
            );
            assert!(wall_d < 400.0, "seed {seed}: {wall_d} mm");
            assert!(
                wall_d < basic_d - 200.0,
                "seed {seed}: {wall_d} against {basic_d}"
            );
            assert!(wall_ours > 0.5, "seed {seed}: {wall_ours}");
        }
    }

    #[test]
    fn the_wall_follows_the_ball_to_the_goal_and_stays_within_the_goal_area() {
        let g = FieldGeometry::FIVE_A_SIDE;
        let [x, y] = wall_centre(&g, [0.0, 0.0]);
        assert_eq!((x, y), (g.half_length_mm() - 150.0 - WALL_GAP_MM, 0.0));
        let [_, y] = wall_centre(&g, [0.0, 600.0]);
        assert!(y > 0.0 && y < 600.0, "{y}");
        let [_, y] = wall_centre(&g, [1000.0, -900.0]);
        assert_eq!(y, -(400.0 - ROBOT_SIZE_MM));
        let [_, y] = wall_centre(&g, [0.0, f32::NAN]);
        assert_eq!(y, 0.0);
    }
}
