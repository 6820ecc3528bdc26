//! Where to look: a region of interest around each tracked object's predicted position.
//!
//! A region is the image of a square on the field, centred on where the object's track
//! predicts it at this frame's capture time, with a half side of the object's extent plus
//! what it may have moved off that prediction in one frame ([`ROBOT_REACH_MM`],
//! [`BALL_REACH_MM`]). Its pixel rectangle is the bounding box of the square's corners and
//! edge midpoints through the calibrated camera model (so the lens' distortion is taken
//! into account), grown by [`EDGE_PX`] pixels and clipped to the image. An object whose
//! blobs are not held whole by a region ([`crate::segment::Rect::holds`]) is not found
//! there, and [`crate::Vision`] searches the whole frame instead.

use shared_types::markings::{PATCH_LENGTH_MM, PATCH_OFFSET_MM, PATCH_WIDTH_MM};
use shared_types::{BALL_RADIUS_MM, MAX_TEAM_SIZE};

use crate::calib::CameraModel;
use crate::segment::Rect;

/// Regions per frame at most: the ball and every robot of both teams.
pub const MAX_ROIS: usize = 1 + 2 * MAX_TEAM_SIZE;

/// How far a robot may be off its prediction after one frame, mm: more than a robot's
/// top speed (1.2 m/s) over one camera period, which covers a collision that stops it
/// dead.
pub const ROBOT_SLACK_MM: f64 = 30.0;
/// The same for the ball, mm: a kick (about 3 m/s) over one camera period, or a bounce
/// off a wall at 2 m/s.
pub const BALL_SLACK_MM: f64 = 70.0;

/// Distance from a robot's centre to the farthest corner of its two patches, mm, rounded
/// up (each patch's centre is `PATCH_OFFSET_MM` ahead of or behind the centre).
pub const PATCH_REACH_MM: f64 = 39.0;
const _: () = {
    let along = (PATCH_OFFSET_MM + PATCH_LENGTH_MM / 2.0) as f64;
    let across = (PATCH_WIDTH_MM / 2.0) as f64;
    assert!(PATCH_REACH_MM * PATCH_REACH_MM >= along * along + across * across);
};
/// Half side of a robot's region, mm: its patches at any heading plus
/// [`ROBOT_SLACK_MM`].
pub const ROBOT_REACH_MM: f64 = PATCH_REACH_MM + ROBOT_SLACK_MM;
/// Half side of the ball's region, mm.
pub const BALL_REACH_MM: f64 = BALL_RADIUS_MM as f64 + BALL_SLACK_MM;

/// Pixels added on every side of a region: the two-pixel ring a blob's refinement reads
/// ([`crate::segment::Segmenter::refine`]) and one for rounding.
pub const EDGE_PX: f64 = 3.0;

/// The pixel rectangle of the field square `centre ± half_mm`, or `None` if it does not
/// reach into the `width × height` image or the model cannot project it.
pub fn rect_around(
    model: &CameraModel,
    centre: [f64; 2],
    half_mm: f64,
    width: u32,
    height: u32,
) -> Option<Rect> {
    let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for (dx, dy) in [
        (-1.0, -1.0),
        (0.0, -1.0),
        (1.0, -1.0),
        (1.0, 0.0),
        (1.0, 1.0),
        (0.0, 1.0),
        (-1.0, 1.0),
        (-1.0, 0.0),
    ] {
        let [u, v] = model.project(centre[0] + dx * half_mm, centre[1] + dy * half_mm);
        if !(u.is_finite() && v.is_finite()) {
            return None;
        }
        (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
    }
    let clip = |x: f64, max: u32| x.clamp(0.0, max as f64) as u16;
    let rect = Rect {
        c0: clip((u0 - EDGE_PX).floor(), width),
        r0: clip((v0 - EDGE_PX).floor(), height),
        c1: clip((u1 + EDGE_PX).ceil() + 1.0, width),
        r1: clip((v1 + EDGE_PX).ceil() + 1.0, height),
    };
    (rect.c0 < rect.c1 && rect.r0 < rect.r1).then_some(rect)
}
