//! The physics parameters, with their defaults and their checks.

use serde::Deserialize;

/// A parameter out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The named parameter has a value outside its allowed range.
    #[error("`{name}` = {value} is out of range: expected {expected}")]
    OutOfRange {
        /// Parameter (config key) name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
}

pub(crate) fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), ParamError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            name,
            value,
            expected,
        })
    }
}

/// Physics parameters. Defaults are documented per field; see the module docs for the model.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsParams {
    /// Motor time constant (first-order lag from wheel reference to wheel speed). Default
    /// 0.04 s; 0 means no lag.
    pub motor_time_constant_s: f32,
    /// Constant part of the ball's rolling deceleration. Default 300 mm/s² (0.3 m/s², the
    /// middle of the 0.1–0.6 m/s² that public simulators use).
    pub ball_rolling_decel_mm_s2: f32,
    /// Viscous part of the ball's deceleration, per second of speed. Default 0.1 /s (adds
    /// 0.1 m/s² at 1 m/s).
    pub ball_viscous_per_s: f32,
    /// Ball–wall coefficient of restitution. Default 0.6.
    pub ball_wall_restitution: f32,
    /// Ball–robot coefficient of restitution. Default 0.5.
    pub ball_robot_restitution: f32,
    /// Safety cap on the ball speed. Default 6000 mm/s (a robot kick reaches about 3 m/s).
    pub max_ball_speed_mm_s: f32,
    /// Longest sub-step; longer steps are split. Default 0.002 s (so 500 Hz and 1 kHz steps
    /// are taken whole).
    pub max_substep_s: f32,
    /// Standard deviation of the per-wheel gain (drawn once from the seed, clamped to
    /// 0.5–1.5): robots that do not drive quite straight in open loop. Default 0.
    pub wheel_gain_sigma: f32,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        PhysicsParams {
            motor_time_constant_s: 0.04,
            ball_rolling_decel_mm_s2: 300.0,
            ball_viscous_per_s: 0.1,
            ball_wall_restitution: 0.6,
            ball_robot_restitution: 0.5,
            max_ball_speed_mm_s: 6000.0,
            max_substep_s: 0.002,
            wheel_gain_sigma: 0.0,
        }
    }
}

impl PhysicsParams {
    /// Checks every parameter's range; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ParamError> {
        let p = self;
        let t = p.motor_time_constant_s as f64;
        check(
            "motor_time_constant_s",
            t,
            (0.0..=10.0).contains(&t),
            "0 ..= 10",
        )?;
        let a = p.ball_rolling_decel_mm_s2 as f64;
        check(
            "ball_rolling_decel_mm_s2",
            a,
            (0.0..=1e5).contains(&a),
            "0 ..= 100000",
        )?;
        let k = p.ball_viscous_per_s as f64;
        check(
            "ball_viscous_per_s",
            k,
            (0.0..=100.0).contains(&k),
            "0 ..= 100",
        )?;
        let e = p.ball_wall_restitution as f64;
        check(
            "ball_wall_restitution",
            e,
            (0.0..=1.0).contains(&e),
            "0 ..= 1",
        )?;
        let e = p.ball_robot_restitution as f64;
        check(
            "ball_robot_restitution",
            e,
            (0.0..=1.0).contains(&e),
            "0 ..= 1",
        )?;
        let v = p.max_ball_speed_mm_s as f64;
        check("max_ball_speed_mm_s", v, v > 0.0, "> 0")?;
        let s = p.max_substep_s as f64;
        check(
            "max_substep_s",
            s,
            (1e-4..=0.01).contains(&s),
            "0.0001 ..= 0.01",
        )?;
        let g = p.wheel_gain_sigma as f64;
        check("wheel_gain_sigma", g, (0.0..=0.5).contains(&g), "0 ..= 0.5")?;
        Ok(())
    }
}
