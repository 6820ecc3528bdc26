//! [`Paced`]: an opposing team that decides at a fixed period of simulated time and holds
//! its wheel references between decisions, as our team does at the camera rate. Zero
//! outside Play; the first step of Play decides at once.

use shared_types::{GamePhase, GroundTruth, MAX_TEAM_SIZE};

use super::Opponents;

/// An opposing team deciding every `period_ns` of simulated time.
#[derive(Debug, Clone)]
pub struct Paced {
    team: Opponents,
    period_ns: u64,
    next_ns: u64,
    refs: [[f32; 2]; MAX_TEAM_SIZE],
}

impl Paced {
    /// `team` deciding every `period_ns` (0: at every call).
    pub fn new(team: Opponents, period_ns: u64) -> Paced {
        Paced {
            team,
            period_ns,
            next_ns: 0,
            refs: [[0.0; 2]; MAX_TEAM_SIZE],
        }
    }

    /// The team.
    pub fn team(&self) -> &Opponents {
        &self.team
    }

    /// Whether a call at `now_ns` in `phase` decides (false: it holds, or returns zero
    /// outside Play, and the caller need not build the truth).
    pub fn due(&self, now_ns: u64, phase: GamePhase) -> bool {
        phase == GamePhase::Play && now_ns >= self.next_ns
    }

    /// The wheel references at `truth.sim_time_ns`: a new decision when one is due, else the
    /// last one; zero outside Play.
    pub fn wheel_refs(&mut self, truth: &GroundTruth, phase: GamePhase) -> [[f32; 2]; 5] {
        if phase != GamePhase::Play {
            self.next_ns = 0;
            self.refs = [[0.0; 2]; MAX_TEAM_SIZE];
        } else if self.due(truth.sim_time_ns, phase) {
            self.refs = self.team.wheel_refs(truth, phase);
            self.next_ns = truth.sim_time_ns.saturating_add(self.period_ns);
        }
        self.refs
    }

    /// The references of the last call.
    pub fn held(&self) -> &[[f32; 2]; MAX_TEAM_SIZE] {
        &self.refs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{World, WorldConfig};
    use runtime::config::OpponentKind;

    /// `basic` at 60 Hz: its references change only at decisions, 16–17 ms apart (the
    /// first step at or after each period), zero outside Play.
    #[test]
    fn it_decides_once_per_period_and_holds_between() {
        let mut world = World::new(WorldConfig::new(5, OpponentKind::Basic, 3)).unwrap();
        world.set_team_ready(true);
        let mut team = Paced::new(
            Opponents::new(OpponentKind::Basic, world.config().geometry, 5),
            1_000_000_000 / 60,
        );
        let (mut decisions, mut changes) = (Vec::new(), 0);
        let mut last = [[f32::NAN; 2]; MAX_TEAM_SIZE];
        for _ in 0..3000 {
            let truth = world.truth();
            let phase = world.phase();
            let due = team.due(truth.sim_time_ns, phase);
            let refs = team.wheel_refs(&truth, phase);
            if phase != GamePhase::Play {
                assert_eq!(refs, [[0.0; 2]; MAX_TEAM_SIZE]);
            } else {
                if due {
                    decisions.push(truth.sim_time_ns);
                }
                if refs != last {
                    changes += 1;
                    assert!(due, "the references changed between decisions");
                }
            }
            last = refs;
            world.step(2e-3, &[[0.0; 2]; MAX_TEAM_SIZE]);
        }
        assert!(decisions.len() > 100, "{} decisions", decisions.len());
        assert!(changes > 100, "{changes} changes");
        for w in decisions.windows(2) {
            let gap = w[1] - w[0];
            // Within one play the period rounded up to the step; across a stoppage, longer.
            assert!(
                gap >= 16_666_667 && (gap <= 18_000_000 || gap > 100_000_000),
                "{w:?}"
            );
        }
    }
}
