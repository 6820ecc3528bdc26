//! What the top-down camera sees: the contract between the camera renderer (`field-sim`) and
//! `vision`. Colours, the layout of the markings on each robot's top, and the lens-model
//! convention. Nothing here is logic; both sides read the same constants.
//!
//! # Colours
//!
//! All colours are 8-bit RGB as the camera would record them under the nominal (mean)
//! lighting. No chromatic colour has a channel above 200, so that the brightest part of the
//! lighting gradient (+25 % by default) does not clip a channel and shift the hue.
//!
//! | thing | colour | hue |
//! |---|---|---|
//! | floor | [`FLOOR_RGB`], dark neutral grey | — |
//! | outside the field (walls, surroundings) | [`SURROUND_RGB`], mid grey | — |
//! | lines and calibration marks | [`LINE_RGB`], white | — |
//! | robot top | [`ROBOT_TOP_RGB`], black | — |
//! | ball | [`BALL_RGB`], orange | 24° |
//! | our team patch | [`OUR_TEAM_RGB`], blue | 219° |
//! | opponents' team patch | [`THEIR_TEAM_RGB`], yellow | 57° |
//! | id 0 … 4 patch | [`ID_PATCH_RGB`]: red, green, cyan, violet, magenta | 351°, 136°, 180°, 279°, 315° |
//!
//! Neighbouring hues on the colour wheel are at least 33° apart, and every chromatic colour
//! has full saturation (its smallest channel is 0), so a classifier by hue with a chroma
//! threshold is unaffected by brightness. Every neutral (floor, top, lines) has zero chroma:
//! a pixel that mixes a patch with any of them keeps the patch's hue, and its chroma is
//! proportional to how much of the pixel the patch covers.
//!
//! # Robot top
//!
//! Seen from above, in the robot frame (+x forward along the heading, +y to the robot's
//! left), centred on the robot centre:
//!
//! ```text
//!        +y
//!   ┌───────────────────────┐  75 mm black square (ROBOT_TOP_RGB)
//!   │   ┌─────┐   ┌─────┐   │
//!   │   │     │   │     │   │
//!   │   │team │gap│ id  │   │ ──▶ +x (heading)
//!   │   │     │   │     │   │
//!   │   └─────┘   └─────┘   │
//!   └───────────────────────┘
//! ```
//!
//! Two rectangular patches, each [`PATCH_LENGTH_MM`] along x by [`PATCH_WIDTH_MM`] along y:
//! the team patch centred at x = -[`PATCH_OFFSET_MM`] (rear half), the id patch at
//! x = +[`PATCH_OFFSET_MM`] (front half). The robot centre is the midpoint of the two patch
//! centres and the heading is the direction from the team patch to the id patch. Between the
//! patches is [`PATCH_GAP_MM`] of black (about 3.4 camera pixels at the default scale), so
//! no pixel ever mixes the two patch colours. The patches sit close to the centre so that a
//! team patch is always nearer its own id patch ([`PATCH_PAIR_DISTANCE_MM`]) than any other
//! robot's ([`FOREIGN_PATCH_MIN_DISTANCE_MM`]), even for robots in contact nose to tail.
//! Opponents carry id patches too (the colour of their index).
//!
//! # Field markings
//!
//! The lines ([`crate::LINE_WIDTH_MM`] wide) are the field boundary (with its cut corners),
//! the halfway line, the centre circle, the two goal areas and the outline of each goal.
//! The calibration marks ([`crate::FieldGeometry::calibration_marks_mm`], discs of
//! [`crate::CALIBRATION_MARK_DIAMETER_MM`]) stand alone: no line is painted within
//! [`MARK_CLEARANCE_MM`] of a mark's centre, so each mark is an isolated white dot.
//!
//! # Image orientation and lens model
//!
//! The camera looks straight down. Image column grows with field +x (column 0 is on our own
//! goal's side) and row grows with field -y (row 0 is the +y side line). Pixel `(col, row)`
//! covers `[col, col+1) × [row, row+1)`; its centre is at `(col + 0.5, row + 0.5)`.
//!
//! Lens distortion is one radial term about the image centre `c = (width/2, height/2)` in
//! normalised coordinates `n = (p - c) / f` with `f = `[`lens_norm_px`]`(width)` (half the
//! image width): `n_distorted = n_ideal · (1 + k1 · |n_ideal|²)`. Negative `k1` is barrel
//! distortion. Vision estimates `k1` in this same convention from the calibration marks.

use crate::geometry::MAX_TEAM_SIZE;

/// An 8-bit RGB colour.
pub type Rgb = [u8; 3];

/// Field floor: dark, neutral.
pub const FLOOR_RGB: Rgb = [38, 38, 38];
/// Everything outside the field and the goals (walls, surroundings): neutral, darker than
/// any line at the dimmest lighting.
pub const SURROUND_RGB: Rgb = [70, 70, 70];
/// Painted lines and calibration marks.
pub const LINE_RGB: Rgb = [215, 215, 215];
/// Robot top: black.
pub const ROBOT_TOP_RGB: Rgb = [14, 14, 14];
/// The ball: orange (hue 24°).
pub const BALL_RGB: Rgb = [200, 80, 0];
/// Our team's patch: blue (hue 219°).
pub const OUR_TEAM_RGB: Rgb = [0, 70, 200];
/// The opponents' team patch: yellow (hue 57°).
pub const THEIR_TEAM_RGB: Rgb = [200, 190, 0];
/// Id patch colours by robot id: red (351°), green (136°), cyan (180°), violet (279°),
/// magenta (315°).
pub const ID_PATCH_RGB: [Rgb; MAX_TEAM_SIZE] = [
    [200, 0, 30],
    [0, 190, 50],
    [0, 190, 190],
    [130, 0, 200],
    [200, 0, 150],
];

/// Team patch colour: ours (blue) or theirs (yellow).
pub const fn team_patch_rgb(ours: bool) -> Rgb {
    if ours {
        OUR_TEAM_RGB
    } else {
        THEIR_TEAM_RGB
    }
}

/// Length of each patch along the robot's heading.
pub const PATCH_LENGTH_MM: f32 = 20.0;
/// Width of each patch across the robot's heading.
pub const PATCH_WIDTH_MM: f32 = 56.0;
/// Distance of each patch centre from the robot centre along the heading (team patch
/// behind, id patch in front).
pub const PATCH_OFFSET_MM: f32 = 17.0;
/// Black gap between the two patches.
pub const PATCH_GAP_MM: f32 = 2.0 * PATCH_OFFSET_MM - PATCH_LENGTH_MM;
/// Black border between a patch and the robot's front or back edge.
pub const PATCH_EDGE_BORDER_MM: f32 =
    crate::geometry::ROBOT_SIZE_MM / 2.0 - PATCH_OFFSET_MM - PATCH_LENGTH_MM / 2.0;

/// Distance between the team and id patch centres of one robot.
pub const PATCH_PAIR_DISTANCE_MM: f32 = 2.0 * PATCH_OFFSET_MM;
/// Smallest distance between a team patch centre and the id patch centre of *another*
/// robot, when the two robots do not overlap (nose to tail, in contact): each centre lies
/// at least `ROBOT_SIZE_MM / 2 - PATCH_OFFSET_MM` inside its own robot's square. It is
/// larger than [`PATCH_PAIR_DISTANCE_MM`], so pairing patches by distance is unambiguous.
pub const FOREIGN_PATCH_MIN_DISTANCE_MM: f32 =
    crate::geometry::ROBOT_SIZE_MM - 2.0 * PATCH_OFFSET_MM;

/// No line is painted within this distance of a calibration mark's centre.
pub const MARK_CLEARANCE_MM: f32 = 30.0;

/// Lens normalisation radius in pixels for an image `width` pixels wide: half the width.
pub fn lens_norm_px(width: u32) -> f32 {
    width as f32 / 2.0
}

const _: () = {
    assert!(PATCH_GAP_MM >= 12.0);
    assert!(PATCH_EDGE_BORDER_MM >= 5.0);
    assert!(PATCH_WIDTH_MM < crate::geometry::ROBOT_SIZE_MM - 10.0);
    assert!(FOREIGN_PATCH_MIN_DISTANCE_MM >= PATCH_PAIR_DISTANCE_MM + 5.0);
};
