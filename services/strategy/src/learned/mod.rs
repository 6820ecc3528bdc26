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
//! **The tile coder** ([`StateCoding::Tiles`], id [`TILES_ENCODING_ID`]): the paper's
//! "linear tile-coding function approximation" of the same variables. [`TILINGS`] = 8
//! tilings, each offset from the others, cover the input `[x / half-length, y /
//! half-width, speed, direction]` ([`tile_input`]); a tile is as wide as the table's cell
//! (1/9 of the length, 1/6 of the width, 250 mm/s, 45°), and tiling 0's tiles are the
//! table's cells (speed is clamped at 500 mm/s, so its second tile is "fast"). Tiling `k`
//! is shifted along input `d` by `((k · (2d + 1)) mod 8) / 8` of a tile (the learning
//! crate's [`learning::cmac`]), so the eight tilings together resolve an eighth of a cell
//! in every input. `Q(x, a, o)` is linear in the active tiles: the mean of their weights
//! (the sum of the weights divided by 8, the same function as a sum of weights one eighth
//! as large), and an update moves each active tile's weight by `α δ`, so `Q` at `x` moves by
//! `α δ` as in the table, and at a nearby input by the fraction of tiles the two share.
//! Direction is not wrapped: 337° and −22° are far apart in the tiles. Tiles per tiling:
//! 10 × 7 × 3 × 9 = 1890 (one more than the cells along each input, for the shift), 15 120
//! in all, 771 120 weights with three actions and 17 opponent actions.
//!
//! The state coding is stored in the policy file (encoding id and layout), so a deployed
//! policy is read back with the coding it was trained with ([`FormationPolicy::from_saved`]).
//!
//! **Opponent action**, [`N_OPPONENT_ACTIONS`] = 17: the cell of Fig. 4 in which the
//! opponent closest to the ball stands. The cells are two rings around the ball, of radii
//! 3 and 6 units with one unit = [`UNIT_MM`] = 75 mm (a robot's side: 225 mm and 450 mm),
//! each cut into the same eight 45° sectors as the ball direction (sector of the vector
//! ball → opponent): cells 0–7 inside the inner circle (distance ≤ 3 units), 8–15 in the
//! outer ring (≤ 6 units). [`FAR_CELL`] = 16 means no opponent within 6 units (or none
//! seen). Ties in distance go to the lower opponent index. This is the paper's CMAC decoder
//! of the opponent's action: its output is one of Fig. 4's 16 cells (a single polar
//! tiling), and the same in every state coding.
//!
//! **The `min` over opponent actions** runs, by default ([`LearnParams::min_over`]), only
//! over the cells observed in the state (in the tile coder: in one of its active tiles), and
//! so does minimax-Q's matrix game; see [`learning::observed`] for the reasons. The plain
//! `min` over all 17 is [`MinOver::All`].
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
//!
//! [`Detections`]: shared_types::Detections
//! [`GameState`]: shared_types::GameState
//! [`Assignment`]: crate::assignment::Assignment

mod encoding;
mod learners;
mod policy;

pub use encoding::{
    encode, encode_state, encoding_id, grid_cell, opponent_action, policy_paths, ring_cell, sector,
    state_index, tile_input, tile_shape, LearnerRole, StateCoding, StateInput, UnknownStateCoding,
    DIRECTIONS, ENCODING_ID, FAR_CELL, FAST_BALL_MM_S, GRID_X, GRID_Y, INNER_RADIUS_UNITS,
    N_ACTIONS, N_OPPONENT_ACTIONS, N_STATES, OUTER_RADIUS_UNITS, RING_CELLS, SINGLE_ENCODING_ID,
    SPEED_LEVELS, TILES_ENCODING_ID, TILE_DIRECTION_FROM_DEG, TILE_INPUTS, TILE_MAX_SPEED_MM_S,
    TILINGS, UNIT_MM,
};
pub use learners::{AnyLearner, LearnParams, Rule};
/// The learning rule (the learning crate's one enum of them).
pub use learning::Algorithm;
/// Which opponent actions the `min` runs over, and how α is set (the learning crate's).
pub use learning::{AlphaSchedule, MinOver};
pub use policy::{Choice, FormationPolicy, PolicyOptions, PolicyStats, Rewards};

#[cfg(test)]
mod tests;
