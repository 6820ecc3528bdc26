//! `swarm`: every field robot goes for the ball, as children play.
//!
//! * Robot 0 (with two or more robots) keeps goal as `basic`'s goalie does.
//! * Every other robot chases the ball as `basic`'s chaser does: it gets behind the ball on
//!   the line to our goal and pushes it there. Nobody holds a position, so the team presses
//!   the ball with four robots and leaves its half to its goalie whenever the ball is in
//!   ours.
//!
//! It sees only ground truth: positions and velocities, never our commands or formation.

use shared_types::{GroundTruth, MAX_TEAM_SIZE};

use super::Opponents;

impl Opponents {
    pub(super) fn swarm(&mut self, truth: &GroundTruth, refs: &mut [[f32; 2]; MAX_TEAM_SIZE]) {
        let ball = [truth.ball.x_mm, truth.ball.y_mm];
        let (first_field, _) = self.goalie_and_chaser(truth, refs);
        for (out, r) in refs
            .iter_mut()
            .zip(truth.theirs.iter())
            .take(self.team_size)
            .skip(first_field)
        {
            *out = self.chase(r, ball);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::opponents::test_harness::mean_against_still;
    use crate::opponents::OpponentKind;

    /// The field robots' mean distance to the ball over `seconds` of play against our team
    /// standing still, and the goals `kind` scored.
    fn field_distance_to_ball(kind: OpponentKind, seed: u64, seconds: u32) -> (f32, u32) {
        mean_against_still(kind, seed, seconds, |world, add| {
            let t = world.truth();
            for r in &t.theirs[1..5] {
                add((r.x_mm - t.ball.x_mm).hypot(r.y_mm - t.ball.y_mm));
            }
        })
    }
    #[test]
    fn every_field_robot_goes_for_the_ball_and_it_scores() {
        for seed in [1, 2] {
            let (swarm, goals) = field_distance_to_ball(OpponentKind::Swarm, seed, 60);
            let (basic, _) = field_distance_to_ball(OpponentKind::Basic, seed, 60);
            println!("seed {seed}: swarm {swarm:.0} mm ({goals} goals), basic {basic:.0} mm");
            assert!(
                swarm < 0.5 * basic,
                "seed {seed}: field robots {swarm} mm from the ball, basic's {basic}"
            );
            assert!(goals >= 1, "seed {seed}: against a team that stands still");
        }
    }
}
