//! Field geometry (FIRA MiroSot / IEEE VSS class) and robot geometry. All in millimetres.
//!
//! The field is described by [`FieldGeometry`], chosen by team size in the config: 5-vs-5 on
//! 2.20 × 1.80 m, 3-vs-3 on 1.50 × 1.30 m. Payload arrays are always sized for
//! [`MAX_TEAM_SIZE`] robots.

/// The largest team the payloads can carry.
pub const MAX_TEAM_SIZE: usize = 5;

/// Robot side length (a 7.5 cm cube).
pub const ROBOT_SIZE_MM: f32 = 75.0;
/// Distance between the two wheels' contact points.
pub const WHEEL_BASE_MM: f32 = 68.0;
/// Top wheel surface speed.
pub const MAX_WHEEL_SPEED_MM_S: f32 = 1200.0;
/// Ball diameter (an orange golf ball).
pub const BALL_DIAMETER_MM: f32 = 42.7;
/// Ball radius.
pub const BALL_RADIUS_MM: f32 = BALL_DIAMETER_MM / 2.0;
/// Ball mass.
pub const BALL_MASS_G: f32 = 46.0;

/// Dimensions of one field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldGeometry {
    /// Length along x, goal line to goal line.
    pub length_mm: f32,
    /// Width along y.
    pub width_mm: f32,
    /// Goal mouth width (along y).
    pub goal_width_mm: f32,
    /// Goal depth behind the goal line (along x).
    pub goal_depth_mm: f32,
    /// Goal area (in front of each goal) depth along x.
    pub goal_area_depth_mm: f32,
    /// Goal area width along y.
    pub goal_area_width_mm: f32,
    /// Side of the 45° triangles that cut each corner.
    pub corner_mm: f32,
    /// Centre circle radius.
    pub center_circle_radius_mm: f32,
}

impl FieldGeometry {
    /// FIRA MiroSot 5-vs-5 (middle league): 2.20 × 1.80 m, 0.40 m goals.
    pub const FIVE_A_SIDE: FieldGeometry = FieldGeometry {
        length_mm: 2200.0,
        width_mm: 1800.0,
        goal_width_mm: 400.0,
        goal_depth_mm: 150.0,
        goal_area_depth_mm: 150.0,
        goal_area_width_mm: 800.0,
        corner_mm: 70.0,
        center_circle_radius_mm: 250.0,
    };

    /// FIRA MiroSot / VSS 3-vs-3 (small league): 1.50 × 1.30 m, 0.40 m goals.
    pub const THREE_A_SIDE: FieldGeometry = FieldGeometry {
        length_mm: 1500.0,
        width_mm: 1300.0,
        goal_width_mm: 400.0,
        goal_depth_mm: 100.0,
        goal_area_depth_mm: 150.0,
        goal_area_width_mm: 700.0,
        corner_mm: 70.0,
        center_circle_radius_mm: 200.0,
    };

    /// The field for a team size: 3 or fewer robots play 3-vs-3, otherwise 5-vs-5.
    pub fn for_team_size(team_size: usize) -> FieldGeometry {
        if team_size <= 3 {
            Self::THREE_A_SIDE
        } else {
            Self::FIVE_A_SIDE
        }
    }

    /// Half the length.
    pub fn half_length_mm(&self) -> f32 {
        self.length_mm / 2.0
    }

    /// Half the width.
    pub fn half_width_mm(&self) -> f32 {
        self.width_mm / 2.0
    }

    /// Centre of the goal we attack.
    pub fn their_goal_mm(&self) -> [f32; 2] {
        [self.half_length_mm(), 0.0]
    }

    /// Centre of the goal we defend.
    pub fn our_goal_mm(&self) -> [f32; 2] {
        [-self.half_length_mm(), 0.0]
    }

    /// Calibration marks painted on the field (white dots of [`CALIBRATION_MARK_DIAMETER_MM`]):
    /// the centre spot, the four free-ball spots, the two penalty spots and eight points near
    /// the corners and side lines. Vision calibrates the camera against these.
    pub fn calibration_marks_mm(&self) -> [[f32; 2]; CALIBRATION_MARK_COUNT] {
        let hl = self.half_length_mm();
        let hw = self.half_width_mm();
        let fx = hl / 2.0; // free-ball spots: quarter lines
        let fy = hw - 250.0_f32.min(hw / 3.0);
        let px = hl - 375.0_f32.min(hl / 3.0);
        let cx = hl - 150.0;
        let cy = hw - 150.0;
        [
            [0.0, 0.0],
            [fx, fy],
            [fx, -fy],
            [-fx, fy],
            [-fx, -fy],
            [px, 0.0],
            [-px, 0.0],
            [cx, cy],
            [cx, -cy],
            [-cx, cy],
            [-cx, -cy],
            [0.0, cy],
            [0.0, -cy],
            [hl / 4.0 * 3.0, cy],
            [-hl / 4.0 * 3.0, -cy],
        ]
    }
}

/// Number of calibration marks on every field.
pub const CALIBRATION_MARK_COUNT: usize = 15;
/// Diameter of a calibration mark.
pub const CALIBRATION_MARK_DIAMETER_MM: f32 = 14.0;
/// Width of the painted white lines.
pub const LINE_WIDTH_MM: f32 = 6.0;

/// Defines `$name`, which wraps an angle (radians) into (−π, π]; non-finite input gives 0.
/// One algorithm for both float widths: `%` is exact, so an angle already in range comes
/// back unchanged and one within a turn of it is moved by exactly one 2π.
macro_rules! wrap_angle_fn {
    ($(#[$doc:meta])* $name:ident, $t:ident) => {
        $(#[$doc])*
        pub fn $name(a: $t) -> $t {
            use core::$t::consts::{PI, TAU};
            if a > -PI && a <= PI {
                return a;
            }
            if !a.is_finite() {
                return 0.0;
            }
            let w = a % TAU;
            if w > PI {
                w - TAU
            } else if w <= -PI {
                w + TAU
            } else {
                w
            }
        }
    };
}

wrap_angle_fn!(
    /// `a` (radians, `f64`) wrapped into (−π, π]; non-finite input gives 0.
    wrap_angle,
    f64
);
wrap_angle_fn!(
    /// `a` (radians, `f32`) wrapped into (−π, π]; non-finite input gives 0.
    wrap_angle_f32,
    f32
);
