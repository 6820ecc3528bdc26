//! The encoding (id [`ENCODING_ID`]): the ball's state and the opponent's action as the
//! paper's learners see them (see the module docs of [`crate::learned`]), and the names of
//! the two learners and their files.

use std::path::Path;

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
