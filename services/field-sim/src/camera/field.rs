//! The static part of the image: floor, surroundings, lines, goals and calibration marks,
//! lit and anti-aliased once, when the camera is built.

use shared_types::markings::{Rgb, FLOOR_RGB, LINE_RGB, MARK_CLEARANCE_MM, SURROUND_RGB};
use shared_types::{
    FieldGeometry, CALIBRATION_MARK_COUNT, CALIBRATION_MARK_DIAMETER_MM, LINE_WIDTH_MM,
};

use super::lens::{Lens, Light};
use super::SUB;

/// The lit background, RGB8 row-major, from the field position of every pixel centre
/// (`world`, row-major): each pixel's field colour (4×4 supersampled where a
/// colour edge comes within reach of the pixel) times its lighting gain.
pub(super) fn background(
    geometry: &FieldGeometry,
    lens: &Lens,
    light: &Light,
    world: &[[f32; 2]],
    width: usize,
    height: usize,
) -> Vec<u8> {
    let field = FieldDrawing::new(geometry);
    let mut out = vec![0u8; width * height * 3];
    for row in 0..height {
        for col in 0..width {
            let [wx, wy] = world[row * width + col];
            let [du, dv] = lens
                .world_per_pixel(wx as f64, wy as f64)
                .map(|v| v.map(|c| c as f32));
            let rho = 0.5 * (norm2(du) + norm2(dv)) + 0.05;
            let colour = if field.edge_distance(wx, wy) > rho {
                field.sample(wx, wy).map(f32::from)
            } else {
                let mut acc = [0.0f32; 3];
                for oy in SUB {
                    for ox in SUB {
                        let c = field
                            .sample(wx + du[0] * ox + dv[0] * oy, wy + du[1] * ox + dv[1] * oy);
                        for ch in 0..3 {
                            acc[ch] += f32::from(c[ch]);
                        }
                    }
                }
                acc.map(|a| a / 16.0)
            };
            let gain = light.at(col, row);
            let idx = (row * width + col) * 3;
            for (dst, c) in out[idx..idx + 3].iter_mut().zip(colour) {
                *dst = (c * gain).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    out
}

fn norm2(v: [f32; 2]) -> f32 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// Maximum number of straight line pieces of a field drawing.
const MAX_SEGMENTS: usize = 32;

/// The static field: floor, surroundings, white lines and calibration marks.
struct FieldDrawing {
    geometry: FieldGeometry,
    segments: [[f32; 4]; MAX_SEGMENTS],
    segment_count: usize,
    marks: [[f32; 2]; CALIBRATION_MARK_COUNT],
}

impl FieldDrawing {
    fn new(g: &FieldGeometry) -> FieldDrawing {
        let mut d = FieldDrawing {
            geometry: *g,
            segments: [[0.0; 4]; MAX_SEGMENTS],
            segment_count: 0,
            marks: g.calibration_marks_mm(),
        };
        let hl = g.half_length_mm();
        let hw = g.half_width_mm();
        let c = g.corner_mm;
        let gw = g.goal_width_mm / 2.0;
        let gd = g.goal_depth_mm;
        let ad = g.goal_area_depth_mm;
        let aw = g.goal_area_width_mm / 2.0;
        for s in [-1.0f32, 1.0] {
            // Side lines, corner cuts, goal lines around the goal mouth.
            d.push([-hl + c, s * hw, hl - c, s * hw]);
            d.push([hl - c, s * hw, hl, s * (hw - c)]);
            d.push([-hl + c, s * hw, -hl, s * (hw - c)]);
            d.push([s * hl, hw - c, s * hl, gw]);
            d.push([s * hl, -gw, s * hl, -(hw - c)]);
            // Goal area.
            d.push([s * (hl - ad), -aw, s * (hl - ad), aw]);
            d.push([s * (hl - ad), aw, s * hl, aw]);
            d.push([s * (hl - ad), -aw, s * hl, -aw]);
            // Goal outline.
            d.push([s * hl, gw, s * (hl + gd), gw]);
            d.push([s * hl, -gw, s * (hl + gd), -gw]);
            d.push([s * (hl + gd), -gw, s * (hl + gd), gw]);
        }
        d.push([0.0, -hw, 0.0, hw]);
        d
    }

    fn push(&mut self, s: [f32; 4]) {
        if self.segment_count < MAX_SEGMENTS {
            self.segments[self.segment_count] = s;
            self.segment_count += 1;
        }
    }

    fn inside_field_or_goal(&self, x: f32, y: f32) -> bool {
        let g = &self.geometry;
        let (ax, ay) = (x.abs(), y.abs());
        let (hl, hw) = (g.half_length_mm(), g.half_width_mm());
        let field = ax <= hl && ay <= hw && ax + ay <= hl + hw - g.corner_mm;
        let goal = ax <= hl + g.goal_depth_mm && ay <= g.goal_width_mm / 2.0;
        field || goal
    }

    fn sample(&self, x: f32, y: f32) -> Rgb {
        let mark_r = CALIBRATION_MARK_DIAMETER_MM / 2.0;
        let mut near_mark = false;
        for m in &self.marks {
            let d2 = (x - m[0]).powi(2) + (y - m[1]).powi(2);
            if d2 <= mark_r * mark_r {
                return LINE_RGB;
            }
            near_mark |= d2 <= MARK_CLEARANCE_MM * MARK_CLEARANCE_MM;
        }
        if !near_mark {
            let half_line = LINE_WIDTH_MM / 2.0;
            let on_segment = self.segments[..self.segment_count]
                .iter()
                .any(|s| segment_distance(x, y, s) <= half_line);
            let r = (x * x + y * y).sqrt();
            if on_segment || (r - self.geometry.center_circle_radius_mm).abs() <= half_line {
                return LINE_RGB;
            }
        }
        if self.inside_field_or_goal(x, y) {
            FLOOR_RGB
        } else {
            SURROUND_RGB
        }
    }

    /// Distance to the nearest colour edge. Region borders (floor to surroundings) all lie
    /// under a line, so only line, mark and clearance edges count.
    fn edge_distance(&self, x: f32, y: f32) -> f32 {
        let mark_r = CALIBRATION_MARK_DIAMETER_MM / 2.0;
        let half_line = LINE_WIDTH_MM / 2.0;
        let mut best = f32::INFINITY;
        for m in &self.marks {
            let d = ((x - m[0]).powi(2) + (y - m[1]).powi(2)).sqrt();
            best = best
                .min((d - mark_r).abs())
                .min((d - MARK_CLEARANCE_MM).abs());
        }
        for s in &self.segments[..self.segment_count] {
            best = best.min((segment_distance(x, y, s) - half_line).abs());
        }
        let r = (x * x + y * y).sqrt();
        best.min(((r - self.geometry.center_circle_radius_mm).abs() - half_line).abs())
    }
}

/// Distance from a point to a segment `[x0, y0, x1, y1]`.
fn segment_distance(x: f32, y: f32, s: &[f32; 4]) -> f32 {
    let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((x - s[0]) * dx + (y - s[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (px, py) = (s[0] + t * dx - x, s[1] + t * dy - y);
    (px * px + py * py).sqrt()
}
