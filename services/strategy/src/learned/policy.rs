//! Steps, rewards and the attacker rule (see the module docs of [`crate::learned`]):
//! [`FormationPolicy`], fixed or learning, and what it counts.

use std::path::Path;

use learning::{Algorithm, Layout, PolicyFileError, Rng};
use shared_types::{
    DefenderPosition, Detections, FieldGeometry, Formation, GamePhase, GameState, Role,
    MAX_TEAM_SIZE,
};

use super::encoding::{
    encode, encoding_id, opponent_action, policy_paths, LearnerRole, StateCoding, StateInput,
    SINGLE_ENCODING_ID,
};
use super::learners::{AnyLearner, LearnParams};
use crate::assignment::Assignment;

/// The reward rules of §2.2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rewards {
    /// Helpers, a goal for us. Paper: +1.
    pub helpers_goal_for: f64,
    /// Helpers, a goal against. Paper: −1.
    pub helpers_goal_against: f64,
    /// Helpers, a helper becomes the attacker. Paper: +0.5.
    pub helpers_become_attacker: f64,
    /// Defender, a goal for us. Paper: none (0).
    pub defender_goal_for: f64,
    /// Defender, a goal against. Paper: −1.
    pub defender_goal_against: f64,
    /// Defender, the defender becomes the attacker. Paper: +1.
    pub defender_become_attacker: f64,
}

impl Rewards {
    /// Exactly the paper's.
    pub const PAPER: Rewards = Rewards {
        helpers_goal_for: 1.0,
        helpers_goal_against: -1.0,
        helpers_become_attacker: 0.5,
        defender_goal_for: 0.0,
        defender_goal_against: -1.0,
        defender_become_attacker: 1.0,
    };

    /// Goals only, for both learners: +1 for a goal for us, −1 for one against, nothing
    /// for a change of attacker (a test of whether the paper's shaping pulls elsewhere).
    pub const GOALS: Rewards = Rewards {
        helpers_goal_for: 1.0,
        helpers_goal_against: -1.0,
        helpers_become_attacker: 0.0,
        defender_goal_for: 1.0,
        defender_goal_against: -1.0,
        defender_become_attacker: 0.0,
    };
}

impl Default for Rewards {
    fn default() -> Self {
        Rewards::PAPER
    }
}

/// The formation and defender position in force.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Choice {
    /// The helpers' formation.
    pub formation: Formation,
    /// The defender's position.
    pub defender: DefenderPosition,
}

impl Choice {
    /// Normal formation, middle defender: what [`crate::Strategy::new`] starts with.
    pub const DEFAULT: Choice = Choice {
        formation: Formation::Normal,
        defender: DefenderPosition::Middle,
    };

    fn from_actions(helpers: usize, defender: usize) -> Choice {
        Choice {
            formation: match helpers {
                0 => Formation::Attack,
                1 => Formation::Normal,
                _ => Formation::Defense,
            },
            defender: match defender {
                0 => DefenderPosition::Left,
                1 => DefenderPosition::Middle,
                _ => DefenderPosition::Right,
            },
        }
    }
}

/// How the policy behaves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicyOptions {
    /// Update the tables from experience.
    pub learn: bool,
    /// Explore (ε-greedy, or minimax-Q's ε-mixed); `false` plays the learnt policy.
    pub explore: bool,
    /// The reward rules.
    pub rewards: Rewards,
    /// Seed of the exploration and tie-breaking draws.
    pub seed: u64,
}

impl Default for PolicyOptions {
    fn default() -> Self {
        PolicyOptions {
            learn: true,
            explore: true,
            rewards: Rewards::PAPER,
            seed: 1,
        }
    }
}

/// Counters of a [`FormationPolicy`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PolicyStats {
    /// Actions chosen (steps started).
    pub decisions: u64,
    /// Transitions learnt from (both learners count once).
    pub transitions: u64,
    /// Attacker changes seen in play.
    pub attacker_changes: u64,
    /// Times a helper became the attacker.
    pub helper_became_attacker: u64,
    /// Times the defender became the attacker.
    pub defender_became_attacker: u64,
    /// Decisions per formation (attack, normal, defense).
    pub formations: [u64; 3],
    /// Decisions per defender position (left, middle, right).
    pub defender_positions: [u64; 3],
}

#[derive(Debug, Clone, Copy)]
struct Step {
    state: StateInput,
    helpers_action: usize,
    defender_action: usize,
    helpers_reward: f64,
    defender_reward: f64,
}

#[derive(Clone)]
enum Mode {
    Fixed,
    Learning(Box<[AnyLearner; 2]>),
}

/// Chooses the helpers' formation and the defender's position: fixed, or learnt by one of
/// the three rules. Call [`FormationPolicy::on_frame`] after every
/// [`crate::Strategy::decide`] and apply the [`Choice`] it returns.
#[derive(Clone)]
pub struct FormationPolicy {
    geometry: FieldGeometry,
    mode: Mode,
    options: PolicyOptions,
    rng: Rng,
    choice: Choice,
    step: Option<Step>,
    last_attacker: Option<u8>,
    last_roles: [Role; MAX_TEAM_SIZE],
    score: Option<(u32, u32)>,
    stats: PolicyStats,
}

impl core::fmt::Debug for FormationPolicy {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("FormationPolicy")
            .field("algo", &self.algo())
            .field("choice", &self.choice)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl FormationPolicy {
    /// A policy that always plays `choice` and learns nothing (the untrained team of a
    /// comparison without learning).
    pub fn fixed(geometry: FieldGeometry, choice: Choice) -> FormationPolicy {
        FormationPolicy::with_mode(geometry, Mode::Fixed, PolicyOptions::default(), choice)
    }

    /// A learning policy with fresh tables.
    pub fn learning(
        geometry: FieldGeometry,
        algo: Algorithm,
        params: &LearnParams,
        options: PolicyOptions,
    ) -> Result<FormationPolicy, learning::BuildError> {
        let learners = Box::new([
            AnyLearner::new(algo, params)?,
            AnyLearner::new(algo, params)?,
        ]);
        Ok(FormationPolicy::with_mode(
            geometry,
            Mode::Learning(learners),
            options,
            Choice::DEFAULT,
        ))
    }

    fn with_mode(
        geometry: FieldGeometry,
        mode: Mode,
        options: PolicyOptions,
        choice: Choice,
    ) -> FormationPolicy {
        FormationPolicy {
            geometry,
            mode,
            rng: Rng::seed_from(options.seed),
            options,
            choice,
            step: None,
            last_attacker: None,
            last_roles: [Role::None; MAX_TEAM_SIZE],
            score: None,
            stats: PolicyStats::default(),
        }
    }

    /// The learning rule, `None` when fixed.
    pub fn algo(&self) -> Option<Algorithm> {
        match &self.mode {
            Mode::Fixed => None,
            Mode::Learning(l) => Some(l[0].algorithm()),
        }
    }

    /// The state coding of the learners, `None` when fixed.
    pub fn state_coding(&self) -> Option<StateCoding> {
        match &self.mode {
            Mode::Fixed => None,
            Mode::Learning(l) => Some(l[0].state_coding()),
        }
    }

    /// The choice in force.
    pub fn choice(&self) -> Choice {
        self.choice
    }

    /// The counters.
    pub fn stats(&self) -> &PolicyStats {
        &self.stats
    }

    /// The options.
    pub fn options(&self) -> &PolicyOptions {
        &self.options
    }

    /// Changes whether the policy learns and explores (the tables are kept).
    pub fn set_learning(&mut self, learn: bool, explore: bool) {
        self.options.learn = learn;
        self.options.explore = explore;
    }

    /// One learner (`None` when fixed).
    pub fn learner(&self, role: LearnerRole) -> Option<&AnyLearner> {
        match &self.mode {
            Mode::Fixed => None,
            Mode::Learning(l) => Some(&l[role as usize]),
        }
    }

    /// Saves both tables as `<dir>/<prefix>.helpers.json` and `<dir>/<prefix>.defender.json`
    /// (nothing when fixed); returns the paths written.
    pub fn save(
        &self,
        dir: &Path,
        prefix: &str,
    ) -> Result<Vec<std::path::PathBuf>, PolicyFileError> {
        let mut written = Vec::new();
        if let Mode::Learning(l) = &self.mode {
            for role in LearnerRole::ALL {
                let path = dir.join(format!("{prefix}.{}.json", role.name()));
                let learner = &l[role as usize];
                learner.save_policy(&path, &encoding_id(learner.state_coding(), role))?;
                written.push(path);
            }
        }
        Ok(written)
    }

    /// Loads both tables saved by [`FormationPolicy::save`]; refuses files of another
    /// algorithm or encoding. Does nothing when fixed.
    pub fn load(&mut self, dir: &Path, prefix: &str) -> Result<(), PolicyFileError> {
        if let Mode::Learning(l) = &mut self.mode {
            for role in LearnerRole::ALL {
                let path = dir.join(format!("{prefix}.{}.json", role.name()));
                let learner = &mut l[role as usize];
                let id = encoding_id(learner.state_coding(), role);
                learner.load_policy(&path, &id)?;
            }
        }
        Ok(())
    }

    /// A learning policy made from the two files at `base` ([`policy_paths`]): the
    /// algorithm, the state coding (from the file's layout: a table or a tile coder) and
    /// the opponent set of the `min` are the ones the helpers' file names, and both files
    /// must be whole, of this format version, of that algorithm, coding and opponent set,
    /// and of this encoding and role, or they are refused with the file named. `params`'
    /// hyperparameters are used if the policy goes on learning.
    pub fn from_saved(
        geometry: FieldGeometry,
        base: &Path,
        params: &LearnParams,
        options: PolicyOptions,
    ) -> Result<FormationPolicy, PolicyFileError> {
        let [helpers, defender] = policy_paths(base);
        let head = learning::Policy::read(&helpers)?;
        let params = LearnParams {
            state: match head.layout {
                Layout::Tabular if head.encoding.starts_with(SINGLE_ENCODING_ID) => {
                    StateCoding::Single
                }
                Layout::Tabular => StateCoding::Table,
                Layout::Cmac(_) => StateCoding::Tiles,
            },
            min_over: head.min_over,
            ..*params
        };
        let algo = head.algorithm;
        let mut p = FormationPolicy::learning(geometry, algo, &params, options).map_err(|e| {
            PolicyFileError {
                path: helpers.clone(),
                error: learning::PolicyError::Corrupt {
                    reason: format!("cannot build its learner: {e}"),
                },
            }
        })?;
        if let Mode::Learning(l) = &mut p.mode {
            for (role, path) in LearnerRole::ALL.into_iter().zip([&helpers, &defender]) {
                let id = encoding_id(params.state, role);
                l[role as usize].load_policy(path, &id)?;
            }
        }
        Ok(p)
    }

    /// The file content of each learner's table with its file name suffix
    /// (`helpers.json`, `defender.json`), for a caller that writes them itself; empty when
    /// fixed.
    pub fn policy_json(&self) -> Vec<(LearnerRole, String)> {
        match &self.mode {
            Mode::Fixed => Vec::new(),
            Mode::Learning(l) => LearnerRole::ALL
                .into_iter()
                .map(|role| {
                    let learner = &l[role as usize];
                    let id = encoding_id(learner.state_coding(), role);
                    (role, learner.to_policy(&id).to_json())
                })
                .collect(),
        }
    }

    /// Copies the tables of `other` (same algorithm) into this policy.
    pub fn copy_tables_from(
        &mut self,
        other: &FormationPolicy,
    ) -> Result<(), learning::PolicyError> {
        if let (Mode::Learning(mine), Mode::Learning(theirs)) = (&mut self.mode, &other.mode) {
            for role in LearnerRole::ALL {
                let id = encoding_id(theirs[role as usize].state_coding(), role);
                let p = theirs[role as usize].to_policy(&id);
                mine[role as usize].apply_policy(&p, &id)?;
            }
        }
        Ok(())
    }

    /// Ends an episode (a round): the running step is dropped without a transition, traces
    /// are cleared, and the score and attacker are forgotten.
    pub fn end_episode(&mut self) {
        self.step = None;
        self.last_attacker = None;
        self.last_roles = [Role::None; MAX_TEAM_SIZE];
        self.score = None;
        if let Mode::Learning(l) = &mut self.mode {
            for learner in l.iter_mut() {
                learner.start_episode();
            }
        }
    }

    /// One frame, after [`crate::Strategy::decide`] made `assignment` from `det`: applies
    /// the rules of the module docs and returns the choice for the next frame. A fixed
    /// policy keeps its choice but counts the same decision points in [`PolicyStats`].
    pub fn on_frame(
        &mut self,
        det: &Detections,
        game: &GameState,
        assignment: &Assignment,
    ) -> Choice {
        let score = (game.score_us, game.score_them);
        let prev_score = self.score.replace(score);
        let prev_roles = core::mem::replace(&mut self.last_roles, assignment.roles);
        let mut learners = match &mut self.mode {
            Mode::Fixed => None,
            Mode::Learning(l) => Some(l),
        };
        let learn = self.options.learn && learners.is_some();
        let r = self.options.rewards;

        // Goals: terminal transitions.
        if let Some((us, them)) = prev_score {
            let (for_us, against) = (score.0.saturating_sub(us), score.1.saturating_sub(them));
            if for_us + against > 0 {
                if let Some(mut step) = self.step.take() {
                    step.helpers_reward += f64::from(for_us) * r.helpers_goal_for
                        + f64::from(against) * r.helpers_goal_against;
                    step.defender_reward += f64::from(for_us) * r.defender_goal_for
                        + f64::from(against) * r.defender_goal_against;
                    if let (true, Some(learners)) = (learn, learners.as_mut()) {
                        let o = opponent_action(det);
                        learners[0].observe(
                            &step.state,
                            step.helpers_action,
                            o,
                            step.helpers_reward,
                            &step.state,
                            true,
                        );
                        learners[1].observe(
                            &step.state,
                            step.defender_action,
                            o,
                            step.defender_reward,
                            &step.state,
                            true,
                        );
                        self.stats.transitions += 1;
                    }
                }
                self.last_attacker = None;
                return self.choice;
            }
        }

        if GamePhase::from_u8(game.phase) != GamePhase::Play || det.calibrated == 0 {
            return self.choice;
        }
        let changed = match (assignment.attacker, self.last_attacker) {
            (Some(now), Some(before)) => now != before,
            _ => false,
        };
        if assignment.attacker.is_some() {
            self.last_attacker = assignment.attacker;
        }
        if self.step.is_some() && !changed {
            return self.choice;
        }

        let state = encode(&self.geometry, det);
        if let Some(mut step) = self.step.take() {
            // The attacker moved to another robot: the step ends here.
            self.stats.attacker_changes += 1;
            let new = assignment
                .attacker
                .map_or(0, |a| a as usize)
                .min(MAX_TEAM_SIZE - 1);
            match prev_roles[new] {
                Role::Helper => {
                    step.helpers_reward += r.helpers_become_attacker;
                    self.stats.helper_became_attacker += 1;
                }
                Role::Defender => {
                    step.defender_reward += r.defender_become_attacker;
                    self.stats.defender_became_attacker += 1;
                }
                _ => {}
            }
            if let (true, Some(learners)) = (learn, learners.as_mut()) {
                let o = opponent_action(det);
                learners[0].observe(
                    &step.state,
                    step.helpers_action,
                    o,
                    step.helpers_reward,
                    &state,
                    false,
                );
                learners[1].observe(
                    &step.state,
                    step.defender_action,
                    o,
                    step.defender_reward,
                    &state,
                    false,
                );
                self.stats.transitions += 1;
            }
        }

        // A new action, in `state` (a fixed policy takes its own again).
        let (helpers_action, defender_action) = match learners {
            Some(learners) => {
                let rng = &mut self.rng;
                let explore = self.options.explore;
                let mut pick = |l: &mut AnyLearner| l.act(&state, explore, rng);
                let h = pick(&mut learners[0]);
                (h, pick(&mut learners[1]))
            }
            None => (
                self.choice.formation as usize,
                self.choice.defender as usize,
            ),
        };
        self.step = Some(Step {
            state,
            helpers_action,
            defender_action,
            helpers_reward: 0.0,
            defender_reward: 0.0,
        });
        self.stats.decisions += 1;
        self.stats.formations[helpers_action.min(2)] += 1;
        self.stats.defender_positions[defender_action.min(2)] += 1;
        self.choice = Choice::from_actions(helpers_action, defender_action);
        self.choice
    }
}
