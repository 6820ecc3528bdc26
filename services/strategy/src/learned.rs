//! The paper's learning of positions (§2.2, §3): the state and opponent-action encoding,
//! the rewards, the "new action only when the attacker changes" rule, and
//! [`FormationPolicy`], which owns the two learners (helpers: the three formations of
//! Fig. 2; defender: the three positions of Fig. 3).
//!
//! It sees only what the control path sees: [`Detections`], the [`GameState`] and the
//! [`Assignment`] the strategy made from them. It never allocates after construction.
//!
//! # The encoding (id [`ENCODING_ID`])
//!
//! **State**, [`N_STATES`] = 6 × 9 × 2 × 8 = 864:
//! * *ball position*: the field (goal lines and side walls, without the goal boxes) cut
//!   into [`GRID_X`] = 9 equal columns along its length (x, 244 mm on the 5-vs-5 field) and
//!   [`GRID_Y`] = 6 equal rows across (y, 300 mm); a ball outside (in a goal box, or by
//!   noise) counts in the nearest cell;
//! * *ball speed*, bipolar: fast when the tracked speed is at least
//!   [`FAST_BALL_MM_S`] (250 mm/s), else slow;
//! * *ball direction*, one of eight symbols: the direction of the tracked velocity in the
//!   field frame (x towards the opponent's goal), in 45° sectors centred on 0°, 45°, …,
//!   315° (symbol `k` covers `k·45° ± 22.5°`, a boundary angle goes to the higher symbol).
//!   A ball with zero or non-finite velocity has symbol 0. Slow balls keep their direction
//!   symbol (the paper encodes all three independently).
//!
//! `state = ((column · 6 + row) · 2 + fast) · 8 + direction`.
//!
//! **Opponent action**, [`N_OPPONENT_ACTIONS`] = 17: the cell of Fig. 4 in which the
//! opponent closest to the ball stands. The cells are two rings around the ball, of radii
//! 3 and 6 units with one unit = [`UNIT_MM`] = 75 mm (a robot's side: 225 mm and 450 mm),
//! each cut into the same eight 45° sectors as the ball direction (sector of the vector
//! ball → opponent): cells 0–7 inside the inner circle (distance ≤ 3 units), 8–15 in the
//! outer ring (≤ 6 units). [`FAR_CELL`] = 16 means no opponent within 6 units (or none
//! seen). Ties in distance go to the lower opponent index.
//!
//! # Steps, rewards and the attacker rule
//!
//! A step of the learners starts with an action (a formation and a defender position,
//! chosen in the step's start state) and ends when the attacker role moves to another
//! robot, or when a goal is scored:
//! * **attacker change** (during Play, the new attacker a robot other than the last one):
//!   the step ends, the transition goes to both learners with the state and opponent cell
//!   observed at that frame, and a new action is chosen there — the only way a new action
//!   is taken in play. Rewards at that moment: helpers +0.5 when the new attacker was a
//!   helper in the previous frame's assignment; defender +1 when it was the defender.
//! * **goal** (the score in [`GameState`] goes up): helpers +1 for us, −1 against; defender
//!   −1 against. The step ends as a *terminal* transition (the kickoff that follows
//!   teleports every robot, so nothing carries over); the next step starts at the first
//!   frame of Play after it.
//! * **first frame of Play** without a step running (match start, after a goal): a step
//!   starts (action chosen) without a transition.
//!
//! Rewards received during a step add up. The opponent action of a transition is the cell
//! observed when the step ends. The end of a round is not terminal: the running step is
//! dropped and traces are cleared ([`FormationPolicy::end_episode`]).
//!
//! The choice takes effect from the frame after the one that triggered it (the caller
//! applies it with [`crate::Strategy::set_formation`] and
//! [`crate::Strategy::set_defender_position`], which act from the next frame).

use std::path::Path;

use learning::{
    Learner, MinimaxQ, MinimaxQParams, PolicyFileError, QLambdaParams, Rng, Tabular,
    WatkinsQLambda, ZeroSumQLambda,
};
use shared_types::{
    DefenderPosition, Detections, FieldGeometry, Formation, GamePhase, GameState, Role,
    MAX_TEAM_SIZE,
};

use crate::assignment::Assignment;

/// Columns of the ball grid, along the field's length.
pub const GRID_X: usize = 9;
/// Rows of the ball grid, across the field.
pub const GRID_Y: usize = 6;
/// Ball speed levels (bipolar: slow, fast).
pub const SPEED_LEVELS: usize = 2;
/// Ball direction symbols.
pub const DIRECTIONS: usize = 8;
/// States of the encoding: 6 × 9 × 2 × 8.
pub const N_STATES: usize = GRID_X * GRID_Y * SPEED_LEVELS * DIRECTIONS;
/// Cells of Fig. 4 (two rings of eight sectors).
pub const RING_CELLS: usize = 16;
/// The opponent-action value for "no opponent within the outer ring".
pub const FAR_CELL: usize = RING_CELLS;
/// Opponent actions: the 16 cells and [`FAR_CELL`].
pub const N_OPPONENT_ACTIONS: usize = RING_CELLS + 1;
/// The paper's "unit" of the rings' radii.
pub const UNIT_MM: f32 = 75.0;
/// Inner ring radius, in units.
pub const INNER_RADIUS_UNITS: f32 = 3.0;
/// Outer ring radius, in units.
pub const OUTER_RADIUS_UNITS: f32 = 6.0;
/// A ball at least this fast is "fast".
pub const FAST_BALL_MM_S: f32 = 250.0;
/// Actions of each learner (three formations, three defender positions).
pub const N_ACTIONS: usize = 3;

/// The id of this encoding, stored in saved policies; a policy saved with another id is
/// refused. Every constant above that changes the meaning of a state or action is in it.
pub const ENCODING_ID: &str =
    "hwang-6x9-v1:grid=9x6,fast>=250mm/s,dir=8x45deg,unit=75mm,rings=3/6,o=16+far";

/// The encoding id of one learner's policy (the role is part of it, so a helpers' policy
/// cannot be loaded into the defender).
pub fn encoding_id(role: LearnerRole) -> String {
    format!("{ENCODING_ID};role={}", role.name())
}

/// The two files of a saved policy named `base`: `<base>.helpers.json` and
/// `<base>.defender.json`, or, when `base` is a folder, `<base>/policy.helpers.json` and
/// `<base>/policy.defender.json` (what `soccer train --out <base>` writes).
pub fn policy_paths(base: &Path) -> [std::path::PathBuf; 2] {
    let stem = if base.is_dir() {
        base.join("policy")
    } else {
        base.to_path_buf()
    };
    LearnerRole::ALL.map(|role| {
        let mut name = stem.as_os_str().to_owned();
        name.push(format!(".{}.json", role.name()));
        std::path::PathBuf::from(name)
    })
}

/// Which of the two learners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LearnerRole {
    /// The helpers' learner: actions are [`Formation`]s.
    Helpers,
    /// The defender's learner: actions are [`DefenderPosition`]s.
    Defender,
}

impl LearnerRole {
    /// Both, in order.
    pub const ALL: [LearnerRole; 2] = [LearnerRole::Helpers, LearnerRole::Defender];

    /// The name used in ids and file names.
    pub fn name(self) -> &'static str {
        match self {
            LearnerRole::Helpers => "helpers",
            LearnerRole::Defender => "defender",
        }
    }
}

/// The 45° sector (0..8) of a direction, sector `k` centred on `k · 45°`; a zero or
/// non-finite vector gives 0.
pub fn sector(dx: f32, dy: f32) -> usize {
    if !(dx.is_finite() && dy.is_finite()) || (dx == 0.0 && dy == 0.0) {
        return 0;
    }
    let a = dy.atan2(dx); // (−π, π]
    let k = (a / core::f32::consts::FRAC_PI_4 + 0.5).floor() as i32;
    k.rem_euclid(DIRECTIONS as i32) as usize
}

/// The grid cell `(column, row)` of a ball position (clamped into the grid; non-finite
/// coordinates count as the centre).
pub fn grid_cell(g: &FieldGeometry, x_mm: f32, y_mm: f32) -> (usize, usize) {
    let cell = |v: f32, half: f32, n: usize| {
        let v = if v.is_finite() { v } else { 0.0 };
        let f = ((v + half) / (2.0 * half) * n as f32).floor();
        (f.max(0.0) as usize).min(n - 1)
    };
    (
        cell(x_mm, g.half_length_mm(), GRID_X),
        cell(y_mm, g.half_width_mm(), GRID_Y),
    )
}

/// The state index of a ball at `(x, y)` moving at `(vx, vy)` (see the module docs).
pub fn state_index(g: &FieldGeometry, x_mm: f32, y_mm: f32, vx_mm_s: f32, vy_mm_s: f32) -> usize {
    let (col, row) = grid_cell(g, x_mm, y_mm);
    let speed2 = vx_mm_s * vx_mm_s + vy_mm_s * vy_mm_s;
    let fast = speed2.is_finite() && speed2 >= FAST_BALL_MM_S * FAST_BALL_MM_S;
    ((col * GRID_Y + row) * SPEED_LEVELS + fast as usize) * DIRECTIONS + sector(vx_mm_s, vy_mm_s)
}

/// The state of one detection message (the ball as detected; an invalid ball counts as
/// still at the centre spot).
pub fn encode_state(g: &FieldGeometry, det: &Detections) -> usize {
    let b = &det.ball;
    if b.valid == 0 {
        return state_index(g, 0.0, 0.0, 0.0, 0.0);
    }
    state_index(g, b.x_mm, b.y_mm, b.vx_mm_s, b.vy_mm_s)
}

/// The Fig. 4 cell of an opponent at `opponent` relative to the ball at `ball`.
pub fn ring_cell(ball: [f32; 2], opponent: [f32; 2]) -> usize {
    let (dx, dy) = (opponent[0] - ball[0], opponent[1] - ball[1]);
    let d2 = dx * dx + dy * dy;
    let inner = INNER_RADIUS_UNITS * UNIT_MM;
    let outer = OUTER_RADIUS_UNITS * UNIT_MM;
    if !d2.is_finite() || d2 > outer * outer {
        FAR_CELL
    } else if d2 <= inner * inner {
        sector(dx, dy)
    } else {
        DIRECTIONS + sector(dx, dy)
    }
}

/// The opponent's action in one detection message: the cell of the valid opponent closest
/// to the ball ([`FAR_CELL`] if none is seen or the ball is invalid).
pub fn opponent_action(det: &Detections) -> usize {
    if det.ball.valid == 0 {
        return FAR_CELL;
    }
    let ball = [det.ball.x_mm, det.ball.y_mm];
    let mut best: Option<([f32; 2], f32)> = None;
    for r in det.theirs.iter().filter(|r| r.valid != 0) {
        let p = [r.x_mm, r.y_mm];
        let d2 = (p[0] - ball[0]).powi(2) + (p[1] - ball[1]).powi(2);
        if d2.is_finite() && best.is_none_or(|(_, b)| d2 < b) {
            best = Some((p, d2));
        }
    }
    best.map_or(FAR_CELL, |(p, _)| ring_cell(ball, p))
}

/// The reward rules of §2.2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rewards {
    /// Helpers, a goal for us. Paper: +1.
    pub helpers_goal_for: f64,
    /// Helpers, a goal against. Paper: −1.
    pub helpers_goal_against: f64,
    /// Helpers, a helper becomes the attacker. Paper: +0.5.
    pub helpers_become_attacker: f64,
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
        defender_goal_against: -1.0,
        defender_become_attacker: 1.0,
    };
}

impl Default for Rewards {
    fn default() -> Self {
        Rewards::PAPER
    }
}

/// One of the three learning rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Algo {
    /// The paper's Zero-Sum Q(λ).
    Zsq,
    /// Watkins's Q(λ) (ignores the opponent's action).
    QLambda,
    /// Littman's minimax-Q.
    MinimaxQ,
}

impl Algo {
    /// All three, in the paper's order of Fig. 9.
    pub const ALL: [Algo; 3] = [Algo::QLambda, Algo::MinimaxQ, Algo::Zsq];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Zsq => "zsq",
            Algo::QLambda => "qlambda",
            Algo::MinimaxQ => "minimaxq",
        }
    }

    /// The paper's name.
    pub fn paper_name(self) -> &'static str {
        match self {
            Algo::Zsq => "Zero-Sum Q(λ)",
            Algo::QLambda => "Q(λ)",
            Algo::MinimaxQ => "minimax-Q",
        }
    }
}

impl Algo {
    /// The rule of a policy file's algorithm.
    pub fn of(algorithm: learning::Algorithm) -> Algo {
        match algorithm {
            learning::Algorithm::ZeroSumQLambda => Algo::Zsq,
            learning::Algorithm::WatkinsQLambda => Algo::QLambda,
            learning::Algorithm::MinimaxQ => Algo::MinimaxQ,
        }
    }
}

impl core::fmt::Display for Algo {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl core::str::FromStr for Algo {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Algo::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| format!("unknown algorithm `{s}`: expected zsq, qlambda or minimaxq"))
    }
}

/// The hyperparameters, the same for the three rules so that only the rule differs. The
/// paper gives none; these are the learning crate's Q(λ) defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnParams {
    /// Learning rate α (constant). Default 0.1.
    pub alpha: f64,
    /// Discount γ per step (a step lasts until the attacker changes). Default 0.9.
    pub gamma: f64,
    /// Trace decay λ (Q(λ) and Zero-Sum Q(λ)). Default 0.8.
    pub lambda: f64,
    /// Exploration ε. Default 0.1.
    pub epsilon: f64,
}

impl Default for LearnParams {
    fn default() -> Self {
        LearnParams {
            alpha: 0.1,
            gamma: 0.9,
            lambda: 0.8,
            epsilon: 0.1,
        }
    }
}

impl LearnParams {
    fn q_lambda(&self) -> QLambdaParams {
        QLambdaParams {
            alpha: self.alpha,
            gamma: self.gamma,
            lambda: self.lambda,
            epsilon: self.epsilon,
            ..QLambdaParams::default()
        }
    }

    fn minimax(&self) -> MinimaxQParams {
        MinimaxQParams {
            alpha: self.alpha,
            alpha_decay: 1.0,
            gamma: self.gamma,
            epsilon: self.epsilon,
        }
    }
}

/// One learner of any of the three rules, over the table of this encoding.
#[derive(Debug, Clone)]
pub enum AnyLearner {
    /// Zero-Sum Q(λ) on `Q(s, a, o)`.
    Zsq(ZeroSumQLambda),
    /// Watkins Q(λ) on `Q(s, a)`.
    QLambda(WatkinsQLambda),
    /// minimax-Q on `Q(s, a, o)`.
    MinimaxQ(MinimaxQ),
}

/// The learner interface over the table.
pub type TableLearner = dyn Learner<State = usize, Values = Tabular>;

impl AnyLearner {
    /// A fresh learner (all values 0).
    pub fn new(algo: Algo, params: &LearnParams) -> Result<AnyLearner, learning::BuildError> {
        Ok(match algo {
            Algo::Zsq => AnyLearner::Zsq(ZeroSumQLambda::tabular(
                N_STATES,
                N_ACTIONS,
                N_OPPONENT_ACTIONS,
                params.q_lambda(),
            )?),
            Algo::QLambda => AnyLearner::QLambda(WatkinsQLambda::tabular(
                N_STATES,
                N_ACTIONS,
                params.q_lambda(),
            )?),
            Algo::MinimaxQ => AnyLearner::MinimaxQ(MinimaxQ::tabular(
                N_STATES,
                N_ACTIONS,
                N_OPPONENT_ACTIONS,
                params.minimax(),
            )?),
        })
    }

    /// The learner.
    pub fn get(&mut self) -> &mut TableLearner {
        match self {
            AnyLearner::Zsq(l) => l,
            AnyLearner::QLambda(l) => l,
            AnyLearner::MinimaxQ(l) => l,
        }
    }

    /// The learner, read only.
    pub fn get_ref(&self) -> &TableLearner {
        match self {
            AnyLearner::Zsq(l) => l,
            AnyLearner::QLambda(l) => l,
            AnyLearner::MinimaxQ(l) => l,
        }
    }

    fn observe(&mut self, s: usize, a: usize, o: usize, r: f64, next: usize, terminal: bool) {
        let l = self.get();
        let o = if l.models_opponent() { o } else { 0 };
        l.observe(&s, a, o, r, &next, terminal);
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
    state: usize,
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
        algo: Algo,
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
    pub fn algo(&self) -> Option<Algo> {
        match &self.mode {
            Mode::Fixed => None,
            Mode::Learning(l) => Some(match l[0] {
                AnyLearner::Zsq(_) => Algo::Zsq,
                AnyLearner::QLambda(_) => Algo::QLambda,
                AnyLearner::MinimaxQ(_) => Algo::MinimaxQ,
            }),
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
                l[role as usize]
                    .get_ref()
                    .save_policy(&path, &encoding_id(role))?;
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
                l[role as usize]
                    .get()
                    .load_policy(&path, &encoding_id(role))?;
            }
        }
        Ok(())
    }

    /// A learning policy made from the two files at `base` ([`policy_paths`]): the
    /// algorithm is the one the helpers' file names, and both files must be whole, of this
    /// format version, of that algorithm and of this encoding and role, or they are refused
    /// with the file named. `params` are used if the policy goes on learning.
    pub fn from_saved(
        geometry: FieldGeometry,
        base: &Path,
        params: &LearnParams,
        options: PolicyOptions,
    ) -> Result<FormationPolicy, PolicyFileError> {
        let [helpers, defender] = policy_paths(base);
        let algo = Algo::of(learning::Policy::read(&helpers)?.algorithm);
        let mut p = FormationPolicy::learning(geometry, algo, params, options).map_err(|e| {
            PolicyFileError {
                path: helpers.clone(),
                error: learning::PolicyError::Corrupt {
                    reason: format!("cannot build its learner: {e}"),
                },
            }
        })?;
        if let Mode::Learning(l) = &mut p.mode {
            for (role, path) in LearnerRole::ALL.into_iter().zip([&helpers, &defender]) {
                l[role as usize]
                    .get()
                    .load_policy(path, &encoding_id(role))?;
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
                    let json = l[role as usize]
                        .get_ref()
                        .to_policy(&encoding_id(role))
                        .to_json();
                    (role, json)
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
                let id = encoding_id(role);
                let p = theirs[role as usize].get_ref().to_policy(&id);
                mine[role as usize].get().apply_policy(&p, &id)?;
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
                learner.get().start_episode();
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
                    step.defender_reward += f64::from(against) * r.defender_goal_against;
                    if let (true, Some(learners)) = (learn, learners.as_mut()) {
                        let o = opponent_action(det);
                        learners[0].observe(
                            step.state,
                            step.helpers_action,
                            o,
                            step.helpers_reward,
                            step.state,
                            true,
                        );
                        learners[1].observe(
                            step.state,
                            step.defender_action,
                            o,
                            step.defender_reward,
                            step.state,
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

        let state = encode_state(&self.geometry, det);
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
                    step.state,
                    step.helpers_action,
                    o,
                    step.helpers_reward,
                    state,
                    false,
                );
                learners[1].observe(
                    step.state,
                    step.defender_action,
                    o,
                    step.defender_reward,
                    state,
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
                let mut pick = |l: &mut AnyLearner| {
                    let l = l.get();
                    if explore {
                        l.act(&state, rng)
                    } else {
                        l.greedy_action(&state, rng)
                    }
                };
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

#[cfg(test)]
mod tests {
    use super::*;
    use learning::ValueFunction;
    use shared_types::{DetectedBall, DetectedRobot};

    const G: FieldGeometry = FieldGeometry::FIVE_A_SIDE;

    fn det(ball: [f32; 4], theirs: &[[f32; 2]]) -> Detections {
        let mut d = Detections {
            ball: DetectedBall {
                x_mm: ball[0],
                y_mm: ball[1],
                vx_mm_s: ball[2],
                vy_mm_s: ball[3],
                valid: 1,
                ..DetectedBall::default()
            },
            calibrated: 1,
            ..Detections::default()
        };
        for (slot, p) in d.theirs.iter_mut().zip(theirs) {
            *slot = DetectedRobot {
                x_mm: p[0],
                y_mm: p[1],
                valid: 1,
                ..DetectedRobot::default()
            };
        }
        d
    }

    #[test]
    fn the_state_space_has_864_states_and_every_index_is_reached() {
        assert_eq!(N_STATES, 864);
        let mut seen = vec![false; N_STATES];
        for gx in 0..GRID_X {
            for gy in 0..GRID_Y {
                let x = -1100.0 + (gx as f32 + 0.5) * 2200.0 / 9.0;
                let y = -900.0 + (gy as f32 + 0.5) * 300.0;
                for speed in [100.0, 1000.0] {
                    for k in 0..8 {
                        let a = k as f32 * core::f32::consts::FRAC_PI_4;
                        let s = state_index(&G, x, y, speed * a.cos(), speed * a.sin());
                        assert_eq!(s, ((gx * 6 + gy) * 2 + (speed > 250.0) as usize) * 8 + k);
                        seen[s] = true;
                    }
                }
            }
        }
        assert!(seen.iter().all(|s| *s));
    }

    #[test]
    fn grid_clamps_balls_outside_the_field() {
        assert_eq!(grid_cell(&G, -1200.0, 0.0), (0, 3));
        assert_eq!(grid_cell(&G, 1200.0, -2000.0), (8, 0));
        assert_eq!(grid_cell(&G, f32::NAN, 899.9), (4, 5));
    }

    #[test]
    fn speed_is_bipolar_at_250_mm_s() {
        let slow = state_index(&G, 0.0, 0.0, 249.0, 0.0);
        let fast = state_index(&G, 0.0, 0.0, 250.0, 0.0);
        assert_eq!(fast - slow, DIRECTIONS);
    }

    #[test]
    fn sectors_are_centred_on_multiples_of_45_degrees() {
        assert_eq!(sector(1.0, 0.0), 0);
        assert_eq!(sector(1.0, 0.3), 0);
        assert_eq!(sector(1.0, 1.0), 1);
        assert_eq!(sector(0.0, 1.0), 2);
        assert_eq!(sector(-1.0, 0.0), 4);
        assert_eq!(sector(0.0, -1.0), 6);
        assert_eq!(sector(1.0, -0.3), 0);
        assert_eq!(sector(1.0, -0.5), 7);
        assert_eq!(sector(0.0, 0.0), 0);
        assert_eq!(sector(f32::NAN, 1.0), 0);
    }

    #[test]
    fn the_opponent_closest_to_the_ball_gives_the_cell() {
        // Inner ring: 3 units = 225 mm.
        let d = det([0.0, 0.0, 0.0, 0.0], &[[500.0, 0.0], [0.0, 200.0]]);
        assert_eq!(opponent_action(&d), 2);
        // Outer ring: between 225 and 450 mm.
        let d = det([100.0, 0.0, 0.0, 0.0], &[[-200.0, 0.0], [900.0, 0.0]]);
        assert_eq!(opponent_action(&d), 8 + 4);
        // Beyond 6 units, or nobody.
        let d = det([0.0, 0.0, 0.0, 0.0], &[[451.0, 0.0]]);
        assert_eq!(opponent_action(&d), FAR_CELL);
        assert_eq!(opponent_action(&det([0.0; 4], &[])), FAR_CELL);
        // On the inner radius exactly: inner.
        assert_eq!(ring_cell([0.0, 0.0], [225.0, 0.0]), 0);
        assert_eq!(ring_cell([0.0, 0.0], [450.0, 0.0]), 8);
    }

    fn assignment(attacker: u8, helpers: [u8; 2], defender: u8) -> Assignment {
        let mut a = Assignment::empty(Formation::Normal, DefenderPosition::Middle);
        a.attacker = Some(attacker);
        a.roles[attacker as usize] = Role::Attacker;
        for h in helpers {
            a.roles[h as usize] = Role::Helper;
        }
        a.roles[defender as usize] = Role::Defender;
        let goalie = (0..5u8)
            .find(|i| *i != attacker && !helpers.contains(i) && *i != defender)
            .unwrap();
        a.roles[goalie as usize] = Role::Goalie;
        a.goalie = Some(goalie);
        a.defender = Some(defender);
        a
    }

    fn play(score: (u32, u32)) -> GameState {
        GameState {
            phase: GamePhase::Play as u8,
            score_us: score.0,
            score_them: score.1,
            ..GameState::default()
        }
    }

    fn zsq(learn: bool) -> FormationPolicy {
        let options = PolicyOptions {
            learn,
            explore: false,
            ..PolicyOptions::default()
        };
        FormationPolicy::learning(G, Algo::Zsq, &LearnParams::default(), options).unwrap()
    }

    fn q(p: &FormationPolicy, role: LearnerRole, s: usize, a: usize, o: usize) -> f64 {
        match p.learner(role).unwrap() {
            AnyLearner::Zsq(l) => l.values().get(s, a, o),
            _ => unreachable!(),
        }
    }

    #[test]
    fn a_new_action_only_when_the_attacker_moves_to_another_robot() {
        let mut p = zsq(true);
        let d = det([0.0, 0.0, 0.0, 0.0], &[]);
        p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        assert_eq!(
            p.stats().decisions,
            1,
            "the first frame of play starts a step"
        );
        for _ in 0..10 {
            p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        }
        assert_eq!(p.stats().decisions, 1);
        // Roles among the others change, the attacker stays: no new action.
        p.on_frame(&d, &play((0, 0)), &assignment(1, [2, 4], 3));
        assert_eq!(p.stats().decisions, 1);
        // The attacker moves: a transition and a new action.
        p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
        assert_eq!(p.stats().decisions, 2);
        assert_eq!(p.stats().transitions, 1);
        // Outside play nothing happens.
        let stop = GameState {
            phase: GamePhase::Stop as u8,
            ..GameState::default()
        };
        p.on_frame(&d, &stop, &assignment(4, [1, 3], 2));
        assert_eq!(p.stats().decisions, 2);
    }

    #[test]
    fn helpers_earn_half_a_point_when_a_helper_becomes_the_attacker() {
        let mut p = zsq(true);
        let d = det([0.0, 0.0, 0.0, 0.0], &[]);
        let s = encode_state(&G, &d);
        p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        let (a_h, a_d) = (p.choice().formation as usize, p.choice().defender as usize);
        // Robot 3 was a helper.
        p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
        let alpha = LearnParams::default().alpha;
        assert!((q(&p, LearnerRole::Helpers, s, a_h, FAR_CELL) - alpha * 0.5).abs() < 1e-12);
        assert_eq!(q(&p, LearnerRole::Defender, s, a_d, FAR_CELL), 0.0);
        assert_eq!(p.stats().helper_became_attacker, 1);
    }

    #[test]
    fn the_defender_earns_a_point_when_it_becomes_the_attacker() {
        let mut p = zsq(true);
        let d = det([0.0, 0.0, 0.0, 0.0], &[]);
        let s = encode_state(&G, &d);
        p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        let (a_h, a_d) = (p.choice().formation as usize, p.choice().defender as usize);
        p.on_frame(&d, &play((0, 0)), &assignment(2, [3, 4], 1));
        let alpha = LearnParams::default().alpha;
        assert!((q(&p, LearnerRole::Defender, s, a_d, FAR_CELL) - alpha).abs() < 1e-12);
        assert_eq!(q(&p, LearnerRole::Helpers, s, a_h, FAR_CELL), 0.0);
    }

    #[test]
    fn goals_end_the_step_with_the_papers_rewards() {
        let alpha = LearnParams::default().alpha;
        let d = det([0.0, 0.0, 0.0, 0.0], &[]);
        let s = encode_state(&G, &d);
        // A goal for us: helpers +1, defender 0.
        let mut p = zsq(true);
        p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        let c = p.choice();
        p.on_frame(&d, &play((1, 0)), &assignment(1, [3, 4], 2));
        assert!(
            (q(&p, LearnerRole::Helpers, s, c.formation as usize, FAR_CELL) - alpha).abs() < 1e-12
        );
        assert_eq!(
            q(&p, LearnerRole::Defender, s, c.defender as usize, FAR_CELL),
            0.0
        );
        // The next step starts at the next frame of play, without a transition.
        p.on_frame(&d, &play((1, 0)), &assignment(1, [3, 4], 2));
        assert_eq!((p.stats().decisions, p.stats().transitions), (2, 1));
        // A goal against: helpers −1, defender −1.
        let mut p = zsq(true);
        p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        let c = p.choice();
        p.on_frame(&d, &play((0, 1)), &assignment(1, [3, 4], 2));
        assert!(
            (q(&p, LearnerRole::Helpers, s, c.formation as usize, FAR_CELL) + alpha).abs() < 1e-12
        );
        assert!(
            (q(&p, LearnerRole::Defender, s, c.defender as usize, FAR_CELL) + alpha).abs() < 1e-12
        );
    }

    #[test]
    fn a_fixed_policy_never_changes_and_a_frozen_one_never_learns() {
        let mut f = FormationPolicy::fixed(
            G,
            Choice {
                formation: Formation::Attack,
                defender: DefenderPosition::Left,
            },
        );
        let d = det([0.0; 4], &[]);
        for k in 0..5u8 {
            let c = f.on_frame(
                &d,
                &play((k as u32, 0)),
                &assignment(k, [(k + 1) % 5, (k + 2) % 5], (k + 3) % 5),
            );
            assert_eq!(c.formation, Formation::Attack);
        }
        let mut p = zsq(false);
        p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
        p.on_frame(&d, &play((1, 0)), &assignment(3, [1, 4], 2));
        assert_eq!(p.stats().transitions, 0);
        let l = p.learner(LearnerRole::Helpers).unwrap().get_ref();
        assert!(l.values().weights().iter().all(|w| *w == 0.0));
    }

    #[test]
    fn policies_round_trip_and_refuse_another_encoding_or_algorithm() {
        let dir = std::env::temp_dir().join(format!("learned-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut p = zsq(true);
        let d = det([0.0; 4], &[]);
        p.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        p.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
        let files = p.save(&dir, "policy").unwrap();
        assert_eq!(files.len(), 2);
        let mut q = zsq(true);
        q.load(&dir, "policy").unwrap();
        assert_eq!(
            p.learner(LearnerRole::Helpers)
                .unwrap()
                .get_ref()
                .values()
                .weights(),
            q.learner(LearnerRole::Helpers)
                .unwrap()
                .get_ref()
                .values()
                .weights()
        );
        let mut m = FormationPolicy::learning(
            G,
            Algo::MinimaxQ,
            &LearnParams::default(),
            PolicyOptions::default(),
        )
        .unwrap();
        assert!(m.load(&dir, "policy").is_err());
        // The helpers' file cannot be loaded as the defender's.
        std::fs::copy(
            dir.join("policy.helpers.json"),
            dir.join("swap.defender.json"),
        )
        .unwrap();
        std::fs::copy(
            dir.join("policy.helpers.json"),
            dir.join("swap.helpers.json"),
        )
        .unwrap();
        assert!(q.load(&dir, "swap").is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_saved_policy_is_found_by_folder_or_base_name_and_knows_its_algorithm() {
        let dir = std::env::temp_dir().join(format!("learned-saved-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut m = FormationPolicy::learning(
            G,
            Algo::MinimaxQ,
            &LearnParams::default(),
            PolicyOptions::default(),
        )
        .unwrap();
        let d = det([0.0; 4], &[[100.0, 0.0]]);
        m.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        m.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
        m.save(&dir, "policy").unwrap();
        let weights = |p: &FormationPolicy, role| {
            p.learner(role)
                .unwrap()
                .get_ref()
                .values()
                .weights()
                .to_vec()
        };
        for base in [dir.clone(), dir.join("policy")] {
            let q = FormationPolicy::from_saved(
                G,
                &base,
                &LearnParams::default(),
                PolicyOptions::default(),
            )
            .unwrap();
            assert_eq!(q.algo(), Some(Algo::MinimaxQ));
            for role in LearnerRole::ALL {
                assert_eq!(weights(&q, role), weights(&m, role));
            }
        }
        // The two files must be of one algorithm: the odd one is named.
        zsq(true).save(&dir, "mixed").unwrap();
        std::fs::copy(
            dir.join("policy.defender.json"),
            dir.join("mixed.defender.json"),
        )
        .unwrap();
        let err = FormationPolicy::from_saved(
            G,
            &dir.join("mixed"),
            &LearnParams::default(),
            PolicyOptions::default(),
        )
        .unwrap_err();
        assert!(err.path.ends_with("mixed.defender.json"), "{err}");
        assert!(matches!(err.error, learning::PolicyError::Algorithm { .. }));
        // A missing file is named too.
        let err = FormationPolicy::from_saved(
            G,
            &dir.join("nothing"),
            &LearnParams::default(),
            PolicyOptions::default(),
        )
        .unwrap_err();
        assert!(err.path.ends_with("nothing.helpers.json"), "{err}");
        assert_eq!(
            policy_paths(&dir.join("x")).map(|p| p.file_name().unwrap().to_owned()),
            ["x.helpers.json", "x.defender.json"].map(std::ffi::OsString::from)
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_fixed_policy_counts_its_decision_points() {
        let mut f = FormationPolicy::fixed(G, Choice::DEFAULT);
        let d = det([0.0; 4], &[]);
        f.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        f.on_frame(&d, &play((0, 0)), &assignment(1, [3, 4], 2));
        f.on_frame(&d, &play((0, 0)), &assignment(3, [1, 4], 2));
        let s = f.stats();
        assert_eq!((s.decisions, s.attacker_changes, s.transitions), (2, 1, 0));
        assert_eq!(s.formations, [0, 2, 0]);
        assert_eq!(s.defender_positions, [0, 2, 0]);
        assert_eq!(f.choice(), Choice::DEFAULT);
    }

    #[test]
    fn algorithm_names_parse() {
        for a in Algo::ALL {
            assert_eq!(a.name().parse::<Algo>(), Ok(a));
        }
        assert!("sarsa".parse::<Algo>().is_err());
    }
}
