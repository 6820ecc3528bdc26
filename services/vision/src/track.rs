//! Tracking: a constant-velocity Kalman filter per object, on fixed-size `nalgebra`
//! matrices (no heap). Position and velocity in the field plane; for robots also heading
//! and turn rate, with the heading innovation wrapped to (-π, π].
//!
//! A measurement far from the prediction (beyond the gate) restarts the track there; an
//! object not measured is predicted for up to `max_unseen` frames, then dropped.

use nalgebra::{SMatrix, SVector};
use shared_types::wrap_angle;

type V4 = SVector<f64, 4>;
type M4 = SMatrix<f64, 4, 4>;
type V2 = SVector<f64, 2>;
type M2 = SMatrix<f64, 2, 2>;

/// Noise parameters of one kind of object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackParams {
    /// White-acceleration process noise, mm/s² (standard deviation).
    pub accel_mm_s2: f64,
    /// Position measurement noise, mm (standard deviation).
    pub measure_mm: f64,
    /// Angular-acceleration process noise, rad/s².
    pub angular_accel_rad_s2: f64,
    /// Heading measurement noise, rad.
    pub measure_rad: f64,
    /// A measurement farther than this from the prediction restarts the track, mm.
    pub gate_mm: f64,
}

impl TrackParams {
    /// Robots: about 1.2 m/s top speed, quick turns.
    pub const ROBOT: TrackParams = TrackParams {
        accel_mm_s2: 4000.0,
        measure_mm: 0.7,
        angular_accel_rad_s2: 60.0,
        measure_rad: 0.015,
        gate_mm: 150.0,
    };
    /// The ball: kicked hard, otherwise rolls.
    pub const BALL: TrackParams = TrackParams {
        accel_mm_s2: 8000.0,
        measure_mm: 0.7,
        angular_accel_rad_s2: 0.0,
        measure_rad: 1.0,
        gate_mm: 250.0,
    };
}

/// One tracked object.
#[derive(Debug, Clone, Copy)]
pub struct Track {
    params: TrackParams,
    x: V4,
    p: M4,
    heading: V2,
    hp: M2,
    alive: bool,
    unseen: u8,
}

/// What a track reports.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackState {
    /// Position x, mm.
    pub x_mm: f64,
    /// Position y, mm.
    pub y_mm: f64,
    /// Velocity x, mm/s.
    pub vx_mm_s: f64,
    /// Velocity y, mm/s.
    pub vy_mm_s: f64,
    /// Heading, rad, (-π, π].
    pub heading_rad: f64,
    /// Turn rate, rad/s.
    pub omega_rad_s: f64,
    /// Frames since the last measurement.
    pub frames_unseen: u8,
}

impl Track {
    /// An empty (dead) track.
    pub fn new(params: TrackParams) -> Track {
        Track {
            params,
            x: V4::zeros(),
            p: M4::identity(),
            heading: V2::zeros(),
            hp: M2::identity(),
            alive: false,
            unseen: 0,
        }
    }

    /// Whether the track reports anything.
    pub fn is_alive(&self) -> bool {
        self.alive
    }

    /// Forgets the track.
    pub fn kill(&mut self) {
        self.alive = false;
    }

    /// Predicted position (valid while alive).
    pub fn position(&self) -> [f64; 2] {
        [self.x[0], self.x[1]]
    }

    /// Whether the track is alive and was measured in its last frame.
    pub fn is_seen(&self) -> bool {
        self.alive && self.unseen == 0
    }

    /// Where the track puts the object `dt` seconds after its last update (valid while
    /// alive), without changing the track.
    pub fn predicted_position(&self, dt: f64) -> [f64; 2] {
        [self.x[0] + self.x[2] * dt, self.x[1] + self.x[3] * dt]
    }

    fn restart(&mut self, pos: [f64; 2], heading: f64) {
        let pm = self.params.measure_mm.powi(2);
        self.x = V4::new(pos[0], pos[1], 0.0, 0.0);
        self.p = M4::from_diagonal(&V4::new(pm, pm, 1.0e6, 1.0e6));
        self.heading = V2::new(wrap_angle(heading), 0.0);
        self.hp = M2::from_diagonal(&V2::new(self.params.measure_rad.powi(2), 100.0));
        self.alive = true;
        self.unseen = 0;
    }

    /// Advances the track by `dt` seconds (`None`: the time step is unknown, the state is
    /// kept as it is).
    pub fn predict(&mut self, dt: Option<f64>) {
        if !self.alive {
            return;
        }
        let Some(dt) = dt else { return };
        let mut f = M4::identity();
        f[(0, 2)] = dt;
        f[(1, 3)] = dt;
        let q = self.params.accel_mm_s2.powi(2);
        let (d2, d3, d4) = (dt * dt, dt * dt * dt / 2.0, dt.powi(4) / 4.0);
        let mut qm = M4::zeros();
        for a in 0..2 {
            qm[(a, a)] = d4 * q;
            qm[(a, a + 2)] = d3 * q;
            qm[(a + 2, a)] = d3 * q;
            qm[(a + 2, a + 2)] = d2 * q;
        }
        self.x = f * self.x;
        self.p = propagate(&self.p, dt) + qm;

        let mut fh = M2::identity();
        fh[(0, 1)] = dt;
        let qa = self.params.angular_accel_rad_s2.powi(2);
        let qh = M2::new(d4 * qa, d3 * qa, d3 * qa, d2 * qa);
        self.heading = fh * self.heading;
        self.heading[0] = wrap_angle(self.heading[0]);
        self.hp = fh * self.hp * fh.transpose() + qh;
    }

    /// Takes a measurement (after [`Track::predict`] for this frame). `heading` is ignored
    /// for the ball (pass 0). `dt_known` false restarts the track.
    pub fn update(&mut self, pos: [f64; 2], heading: f64, dt_known: bool) {
        let far = beyond(pos[0] - self.x[0], pos[1] - self.x[1], self.params.gate_mm);
        if !self.alive || !dt_known || far {
            self.restart(pos, heading);
            return;
        }
        let r = self.params.measure_mm.powi(2);
        // Position: H = [I 0].
        let s = M2::new(
            self.p[(0, 0)] + r,
            self.p[(0, 1)],
            self.p[(1, 0)],
            self.p[(1, 1)] + r,
        );
        if let Some(si) = s.try_inverse() {
            let pht = self.p.fixed_view::<4, 2>(0, 0).into_owned();
            let k = pht * si;
            let y = V2::new(pos[0] - self.x[0], pos[1] - self.x[1]);
            self.x += k * y;
            let mut kh = M4::zeros();
            kh.fixed_view_mut::<4, 2>(0, 0).copy_from(&k);
            self.p = (M4::identity() - kh) * self.p;
        } else {
            self.restart(pos, heading);
            return;
        }
        // Heading: scalar measurement of the first state.
        let rh = self.params.measure_rad.powi(2);
        let sh = self.hp[(0, 0)] + rh;
        let kh = V2::new(self.hp[(0, 0)] / sh, self.hp[(1, 0)] / sh);
        let innov = wrap_angle(heading - self.heading[0]);
        self.heading += kh * innov;
        self.heading[0] = wrap_angle(self.heading[0]);
        let mut ikh = M2::identity();
        ikh[(0, 0)] -= kh[0];
        ikh[(1, 0)] -= kh[1];
        self.hp = ikh * self.hp;
        self.unseen = 0;
    }

    /// Marks a frame without a measurement; the track dies after `max_unseen` such frames.
    pub fn miss(&mut self, max_unseen: u8) {
        if !self.alive {
            return;
        }
        self.unseen = self.unseen.saturating_add(1);
        if self.unseen > max_unseen {
            self.alive = false;
        }
    }

    /// The current estimate, if alive.
    pub fn state(&self) -> Option<TrackState> {
        self.alive.then(|| TrackState {
            x_mm: self.x[0],
            y_mm: self.x[1],
            vx_mm_s: self.x[2],
            vy_mm_s: self.x[3],
            heading_rad: wrap_angle(self.heading[0]),
            omega_rad_s: self.heading[1],
            frames_unseen: self.unseen,
        })
    }
}

/// `F P Fᵀ` for the constant-velocity `F` (the identity with `dt` at (0, 2) and (1, 3)),
/// with what the dense product would compute entry by entry: each entry is an entry of
/// `P` plus at most one `dt ×` product per factor, since the other terms are exact zeros
/// and ones. The dense products were 5 % of a headless match. Only a `−0` can differ, and
/// the `+ Q` after it (whose zeros are `+0`) turns every `−0` into `+0` either way;
/// `tests::the_sparse_propagation_is_the_dense_product` checks the bits.
fn propagate(p: &M4, dt: f64) -> M4 {
    // A = F P: rows 0 and 1 take dt × rows 2 and 3.
    let mut a = *p;
    for i in 0..2 {
        for j in 0..4 {
            a[(i, j)] = p[(i, j)] + dt * p[(i + 2, j)];
        }
    }
    // A Fᵀ: columns 0 and 1 take dt × columns 2 and 3.
    let mut b = a;
    for i in 0..4 {
        for j in 0..2 {
            b[(i, j)] = a[(i, j)] + a[(i, j + 2)] * dt;
        }
    }
    b
}

/// Whether `(dx, dy)` is longer than `gate`: `dx.hypot(dy) > gate`, decided by the squared
/// length where that is unambiguous (hypot is within an ulp; the squares within two), by
/// hypot near the gate.
fn beyond(dx: f64, dy: f64, gate: f64) -> bool {
    let s = dx * dx + dy * dy;
    let g2 = gate * gate;
    if s > g2 * (1.0 + 1e-9) {
        true
    } else if s < g2 * (1.0 - 1e-9) {
        false
    } else {
        dx.hypot(dy) > gate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sparse_propagation_is_the_dense_product() {
        let mut rng = prng::SplitMix64::new(5);
        let mut q = M4::zeros();
        for a in 0..2 {
            q[(a, a)] = 0.3;
            q[(a, a + 2)] = 0.2;
            q[(a + 2, a)] = 0.2;
            q[(a + 2, a + 2)] = 0.1;
        }
        for case in 0..20_000 {
            let mut p = M4::from_fn(|_, _| 1e4 * (rng.uniform_f64() - 0.5));
            if case % 3 == 0 {
                // Zeros and signed zeros, as a restarted track's covariance has.
                p = M4::from_fn(|i, j| match (i + j + case) % 3 {
                    0 => 0.0,
                    1 => -0.0,
                    _ => p[(i, j)],
                });
            }
            let dt = [1.0 / 60.0, 0.0, 0.05 * rng.uniform_f64()][case % 3];
            let mut f = M4::identity();
            f[(0, 2)] = dt;
            f[(1, 3)] = dt;
            let dense = f * p * f.transpose() + q;
            let sparse = propagate(&p, dt) + q;
            for (d, s) in dense.iter().zip(sparse.iter()) {
                assert_eq!(d.to_bits(), s.to_bits(), "case {case}: {p} dt {dt}");
            }
        }
    }

    #[test]
    fn the_gate_is_hypot() {
        let mut rng = prng::SplitMix64::new(9);
        for gate in [150.0, 250.0] {
            for _ in 0..200_000 {
                let angle = core::f64::consts::TAU * rng.uniform_f64();
                // Lengths within a few ulps of the gate, and anywhere.
                let len = gate * (1.0 + 4e-16 * (rng.uniform_f64() - 0.5) * 8.0);
                let len = if rng.uniform_f64() < 0.5 {
                    len
                } else {
                    400.0 * rng.uniform_f64()
                };
                let (dx, dy) = (len * angle.cos(), len * angle.sin());
                assert_eq!(
                    beyond(dx, dy, gate),
                    dx.hypot(dy) > gate,
                    "{dx} {dy} {gate}"
                );
            }
            for v in [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e200, 0.0] {
                assert_eq!(beyond(v, 1.0, gate), v.hypot(1.0) > gate, "{v}");
                assert_eq!(beyond(1.0, v, gate), 1.0f64.hypot(v) > gate, "{v}");
            }
        }
    }

    #[test]
    fn follows_constant_velocity_and_coasts() {
        let mut t = Track::new(TrackParams::ROBOT);
        let dt = 1.0 / 60.0;
        for k in 0..60 {
            let tt = k as f64 * dt;
            t.predict(Some(dt));
            t.update(
                [100.0 + 500.0 * tt, -50.0 - 200.0 * tt],
                3.0 + 2.0 * tt,
                true,
            );
        }
        let s = t.state().unwrap();
        assert!(
            (s.vx_mm_s - 500.0).abs() < 5.0 && (s.vy_mm_s + 200.0).abs() < 5.0,
            "{s:?}"
        );
        // Heading crosses ±π: the turn rate must still come out right.
        assert!((s.omega_rad_s - 2.0).abs() < 0.1, "{s:?}");
        for _ in 0..3 {
            t.predict(Some(dt));
            t.miss(3);
        }
        let s = t.state().unwrap();
        assert_eq!(s.frames_unseen, 3);
        t.predict(Some(dt));
        t.miss(3);
        assert!(t.state().is_none());
    }

    #[test]
    fn a_jump_restarts_the_track() {
        let mut t = Track::new(TrackParams::BALL);
        t.update([0.0, 0.0], 0.0, true);
        t.predict(Some(0.016));
        t.update([900.0, 0.0], 0.0, true);
        let s = t.state().unwrap();
        assert_eq!((s.x_mm, s.vx_mm_s), (900.0, 0.0));
    }
}
