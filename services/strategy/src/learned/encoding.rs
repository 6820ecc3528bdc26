//! The encoding (id [`ENCODING_ID`], [`TILES_ENCODING_ID`] for the tile coder, or
//! [`SINGLE_ENCODING_ID`] for the one-state ablation): the ball's state and the opponent's
//! action as the paper's learners see them (see the module docs of [`crate::learned`]), and
//! the names of the two learners and their files.

use std::path::Path;

use learning::{CmacDimension, CmacShape};
use shared_types::{Detections, FieldGeometry};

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

/// Offset tilings of the tile coder.
pub const TILINGS: usize = 8;
/// Inputs of the tile coder: x, y, speed, direction.
pub const TILE_INPUTS: usize = 4;
/// The tile coder's speed axis ends here (two tiles of [`FAST_BALL_MM_S`]); faster balls
/// count as this fast.
pub const TILE_MAX_SPEED_MM_S: f64 = SPEED_LEVELS as f64 * FAST_BALL_MM_S as f64;
/// The tile coder's direction axis starts here, so that tiling 0's eight 45° tiles are the
/// table's direction sectors (`k · 45° ± 22.5°`).
pub const TILE_DIRECTION_FROM_DEG: f64 = -22.5;

/// The id of the tile coder's encoding. The tile geometry itself is in the policy file's
/// layout and is checked too.
pub const TILES_ENCODING_ID: &str = "hwang-tiles-v1:x=9/field-length,y=6/field-width,speed=2x250mm/s,dir=8x45deg,tilings=8;unit=75mm,rings=3/6,o=16+far";

/// The id of the one-state ablation's encoding ([`StateCoding::Single`]).
pub const SINGLE_ENCODING_ID: &str = "hwang-single-v1:states=1;unit=75mm,rings=3/6,o=16+far";

/// How the learners see the ball's state (the opponent's action is the same in all three).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum StateCoding {
    /// A table of the [`N_STATES`] cells of the 6 × 9 grid, bipolar speed and eight
    /// directions.
    #[default]
    Table,
    /// Linear tile coding of the same variables (§2.2): [`TILINGS`] offset tilings over
    /// ball x, y, speed and direction, each tile as wide as the table's cell ([`tile_shape`]).
    Tiles,
    /// One state whatever the ball does: the learner is a bandit over its three actions
    /// (with the opponent's cell still its reply). Not the paper's: an ablation that asks
    /// whether the state spreads the decisions too thinly for the learners to find an
    /// action that is better everywhere.
    Single,
}

impl StateCoding {
    /// All three, in order.
    pub const ALL: [StateCoding; 3] = [StateCoding::Table, StateCoding::Tiles, StateCoding::Single];

    /// The name on the command line and in reports (`table`, `tiles`, `single`).
    pub fn name(self) -> &'static str {
        match self {
            StateCoding::Table => "table",
            StateCoding::Tiles => "tiles",
            StateCoding::Single => "single",
        }
    }

    /// The encoding id of its policies ([`ENCODING_ID`], [`TILES_ENCODING_ID`] or
    /// [`SINGLE_ENCODING_ID`]).
    pub fn encoding(self) -> &'static str {
        match self {
            StateCoding::Table => ENCODING_ID,
            StateCoding::Tiles => TILES_ENCODING_ID,
            StateCoding::Single => SINGLE_ENCODING_ID,
        }
    }
}

impl core::fmt::Display for StateCoding {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a [`StateCoding::name`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown state coding `{0}`: expected table, tiles or single")]
pub struct UnknownStateCoding(pub String);

impl core::str::FromStr for StateCoding {
    type Err = UnknownStateCoding;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        StateCoding::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| UnknownStateCoding(s.to_string()))
    }
}

/// The encoding id of one learner's policy (the role is part of it, so a helpers' policy
/// cannot be loaded into the defender).
pub fn encoding_id(coding: StateCoding, role: LearnerRole) -> String {
    format!("{};role={}", coding.encoding(), role.name())
}

/// The tile coder's geometry: x and y as fractions of the half-length and half-width
/// (−1 … 1) in [`GRID_X`] and [`GRID_Y`] tiles, speed 0 … [`TILE_MAX_SPEED_MM_S`] in
/// [`SPEED_LEVELS`] tiles, direction [`TILE_DIRECTION_FROM_DEG`] … +360° in [`DIRECTIONS`]
/// tiles; [`TILINGS`] tilings, dense.
pub fn tile_shape() -> CmacShape {
    let dim = |lower: f64, upper: f64, tiles: usize| CmacDimension {
        lower,
        upper,
        tiles,
    };
    CmacShape {
        dimensions: vec![
            dim(-1.0, 1.0, GRID_X),
            dim(-1.0, 1.0, GRID_Y),
            dim(0.0, TILE_MAX_SPEED_MM_S, SPEED_LEVELS),
            dim(
                TILE_DIRECTION_FROM_DEG,
                TILE_DIRECTION_FROM_DEG + 360.0,
                DIRECTIONS,
            ),
        ],
        n_tilings: TILINGS,
        hash_size: None,
    }
}

/// The tile coder's input of a ball at `(x, y)` moving at `(vx, vy)`: `[x / half-length,
/// y / half-width, speed mm/s, direction °]`. Non-finite coordinates count as the centre, a
/// zero or non-finite velocity as still with direction 0 (as in the table).
pub fn tile_input(
    g: &FieldGeometry,
    x_mm: f32,
    y_mm: f32,
    vx_mm_s: f32,
    vy_mm_s: f32,
) -> [f64; TILE_INPUTS] {
    let finite = |v: f32| if v.is_finite() { f64::from(v) } else { 0.0 };
    let (vx, vy) = (finite(vx_mm_s), finite(vy_mm_s));
    let speed = (vx * vx + vy * vy).sqrt();
    let mut dir = if speed > 0.0 {
        vy.atan2(vx).to_degrees()
    } else {
        0.0
    };
    if dir < TILE_DIRECTION_FROM_DEG {
        dir += 360.0;
    }
    [
        finite(x_mm) / f64::from(g.half_length_mm()),
        finite(y_mm) / f64::from(g.half_width_mm()),
        speed,
        dir,
    ]
}

/// The state of one frame in both codings: the table's index and the tile coder's input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateInput {
    /// [`encode_state`].
    pub index: usize,
    /// [`tile_input`] of the same ball.
    pub tiles: [f64; TILE_INPUTS],
}

/// [`StateInput`] of one detection message (an invalid ball counts as still at the centre
/// spot).
pub fn encode(g: &FieldGeometry, det: &Detections) -> StateInput {
    let b = &det.ball;
    let (x, y, vx, vy) = if b.valid == 0 {
        (0.0, 0.0, 0.0, 0.0)
    } else {
        (b.x_mm, b.y_mm, b.vx_mm_s, b.vy_mm_s)
    };
    StateInput {
        index: state_index(g, x, y, vx, vy),
        tiles: tile_input(g, x, y, vx, vy),
    }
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
    /// The helpers' learner: actions are [`Formation`](shared_types::Formation)s.
    Helpers,
    /// The defender's learner: actions are [`DefenderPosition`](shared_types::DefenderPosition)s.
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
