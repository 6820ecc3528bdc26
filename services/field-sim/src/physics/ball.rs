//! The ball: rolling resistance, bounces off walls, posts and robots, and a ball squeezed
//! between two bodies.

use super::{
    box_disc_contact, BallState, Physics, BALL_R, EPS, HALF_DIAG, MAX_CONTACTS, ROBOT_COUNT, V2,
};

#[derive(Debug, Clone, Copy, Default)]
struct Contact {
    /// Normal, from the body to the ball.
    n: V2,
    /// Velocity of the body's contact point.
    v: V2,
    /// A robot (else a wall or post).
    robot: bool,
}

/// Contacts of the ball within one sub-step, in a fixed array kept in [`Physics`] (cleared,
/// not rebuilt, at each use).
#[derive(Debug, Clone)]
pub(super) struct Contacts {
    list: [Contact; MAX_CONTACTS],
    len: usize,
}

impl Contacts {
    pub(super) fn new() -> Contacts {
        Contacts {
            list: [Contact::default(); MAX_CONTACTS],
            len: 0,
        }
    }
    pub(super) fn clear(&mut self) {
        self.len = 0;
    }
    fn push(&mut self, n: V2, v: V2, robot: bool) {
        if self.len < MAX_CONTACTS {
            self.list[self.len] = Contact { n, v, robot };
            self.len += 1;
        }
    }
    fn as_slice(&self) -> &[Contact] {
        &self.list[..self.len]
    }
}

impl Physics {
    pub(super) fn step_ball(&mut self, h: f64) {
        self.roll_ball(h);
        self.contacts.clear();
        self.ball_walls(self.params.ball_wall_restitution as f64);
        // Robots within reach of the ball, in slot order; a bounce moves the ball, and the
        // rest are looked at again from where it is then.
        let mut near = self.ball_reach_mask(self.active);
        while near != 0 {
            let k = near.trailing_zeros() as usize;
            near &= near - 1;
            if self.ball_robot(k) {
                near = self.ball_reach_mask(self.active & !((2u16 << k) - 1));
            }
        }
        // A robot may have pushed the ball into a wall: put it back without a bounce.
        self.ball_walls(0.0);
        let list = self.contacts.as_slice();
        let mut squeezed = false;
        for (i, a) in list.iter().enumerate() {
            for b in &list[i + 1..] {
                squeezed |= a.n.dot(b.n) < -0.5;
            }
        }
        if squeezed {
            // Squeezed: no bounce. The ball moves with the squeezing robots (their mean
            // contact velocity) except into a wall: walls win, and robots are pushed back.
            let mut v = V2::new(self.ball.vx_mm_s, self.ball.vy_mm_s);
            let (mut sum, mut robots) = (V2::ZERO, 0usize);
            for c in list.iter().filter(|c| c.robot) {
                sum += c.v;
                robots += 1;
            }
            if robots > 0 {
                v = sum * (1.0 / robots as f64);
            }
            for c in list.iter().filter(|c| !c.robot) {
                let vn = v.dot(c.n);
                if vn < 0.0 {
                    v -= c.n * vn;
                }
            }
            self.ball.vx_mm_s = v.x;
            self.ball.vy_mm_s = v.y;
        }
        if self.contacts.len > 0 {
            for k in 0..ROBOT_COUNT {
                if self.active & (1 << k) != 0 {
                    self.robot_off_ball(k, Some(h));
                }
            }
        }
        self.cap_ball_speed();
    }

    /// Rolling resistance: exact speed decay, trapezoid-rule position.
    fn roll_ball(&mut self, h: f64) {
        let decay = self.step_cache(h).roll_decay;
        let b = &mut self.ball;
        let speed = (b.vx_mm_s * b.vx_mm_s + b.vy_mm_s * b.vy_mm_s).sqrt();
        if speed.is_nan() || speed <= EPS {
            b.vx_mm_s = 0.0;
            b.vy_mm_s = 0.0;
            return;
        }
        let a = self.params.ball_rolling_decel_mm_s2.max(0.0) as f64;
        let k = self.params.ball_viscous_per_s.max(0.0) as f64;
        let (next, travel_time) = if k > EPS {
            let q = a / k;
            let next = (speed + q) * decay - q;
            if next > 0.0 {
                (next, h)
            } else {
                // Stops within the step, after ln((v + q)/q)/k.
                (0.0, (((speed + q) / q).ln() / k).min(h))
            }
        } else {
            let next = speed - a * h;
            if next > 0.0 {
                (next, h)
            } else {
                (0.0, if a > 0.0 { (speed / a).min(h) } else { h })
            }
        };
        let dist = 0.5 * (speed + next) * travel_time;
        let ux = b.vx_mm_s / speed;
        let uy = b.vy_mm_s / speed;
        b.x_mm += ux * dist;
        b.y_mm += uy * dist;
        b.vx_mm_s = ux * next;
        b.vy_mm_s = uy * next;
    }

    /// Ball against the boundary with restitution `e`; records the contacts.
    pub(super) fn ball_walls(&mut self, e: f64) {
        let mut p = V2::new(self.ball.x_mm, self.ball.y_mm);
        if !self.near_boundary(p, BALL_R) {
            return;
        }
        let mut v = V2::new(self.ball.vx_mm_s, self.ball.vy_mm_s);
        for w in &self.walls {
            if w.len <= EPS {
                continue;
            }
            let rel = p - w.a;
            let t = rel.dot(w.dir);
            if t < 0.0 || t > w.len {
                continue;
            }
            let s = rel.dot(w.n);
            if s >= BALL_R || s <= -2.0 * BALL_R {
                continue;
            }
            p += w.n * (BALL_R - s);
            let vn = v.dot(w.n);
            if vn < 0.0 {
                v -= w.n * ((1.0 + e) * vn);
            }
            self.contacts.push(w.n, V2::ZERO, false);
        }
        for (vertex, reflex) in self.vertices.iter().zip(self.reflex.iter()) {
            if !reflex {
                continue;
            }
            let d = p - *vertex;
            let d2 = d.norm2();
            if !(EPS * EPS..BALL_R * BALL_R).contains(&d2) {
                continue;
            }
            let n = d * (1.0 / d2.sqrt());
            p = *vertex + n * BALL_R;
            let vn = v.dot(n);
            if vn < 0.0 {
                v -= n * ((1.0 + e) * vn);
            }
            self.contacts.push(n, V2::ZERO, false);
        }
        self.ball = BallState {
            x_mm: p.x,
            y_mm: p.y,
            vx_mm_s: v.x,
            vy_mm_s: v.y,
        };
    }

    /// The robots of `candidates` that pass [`box_disc_contact`]'s first test against the
    /// ball (within the circumradius plus the ball's radius), for every slot at once.
    fn ball_reach_mask(&self, candidates: u16) -> u16 {
        let b = V2::new(self.ball.x_mm, self.ball.y_mm);
        let reach = HALF_DIAG + BALL_R;
        let mut out = 0u16;
        for (k, r) in self.robots.iter().enumerate() {
            let d = b - V2::new(r.x_mm, r.y_mm);
            // NaN counts as within reach: the exact test decides.
            let far = d.norm2() >= reach * reach;
            out |= (!far as u16) << k;
        }
        out & candidates
    }

    /// Ball against robot `k`: pushes the ball out and applies the restitution to the
    /// approaching velocity relative to the robot's contact point. Returns whether they
    /// touched (and the ball was moved).
    fn ball_robot(&mut self, k: usize) -> bool {
        let r = self.robots[k];
        let c = V2::new(r.x_mm, r.y_mm);
        let (ax, ay) = self.axes[k];
        let b = V2::new(self.ball.x_mm, self.ball.y_mm);
        let Some((n, depth, cp)) = box_disc_contact(c, ax, ay, b, BALL_R) else {
            return false;
        };
        let arm = cp - c;
        let v_cp = V2::new(r.vx_mm_s, r.vy_mm_s) + V2::new(-arm.y, arm.x) * r.omega_rad_s;
        let p = b + n * depth;
        let mut v = V2::new(self.ball.vx_mm_s, self.ball.vy_mm_s);
        let rel = (v - v_cp).dot(n);
        if rel < 0.0 {
            v -= n * ((1.0 + self.params.ball_robot_restitution as f64) * rel);
        }
        self.ball = BallState {
            x_mm: p.x,
            y_mm: p.y,
            vx_mm_s: v.x,
            vy_mm_s: v.y,
        };
        self.contacts.push(n, v_cp, true);
        true
    }

    /// Moves robot `k` off the ball if they overlap (the ball is held by something else).
    /// The robot must not end up in a wall for it: walls win over the ball. With the
    /// sub-step `h`, the robot's effective velocity is corrected for the move.
    pub(super) fn robot_off_ball(&mut self, k: usize, h: Option<f64>) {
        let c = V2::new(self.robots[k].x_mm, self.robots[k].y_mm);
        let (ax, ay) = self.axes[k];
        let b = V2::new(self.ball.x_mm, self.ball.y_mm);
        // Rounding of the ball's own push-out leaves overlaps of ~1e-13 mm: not a contact.
        if let Some((n, depth, _)) = box_disc_contact(c, ax, ay, b, BALL_R - 1e-6) {
            self.robots[k].x_mm -= n.x * depth;
            self.robots[k].y_mm -= n.y * depth;
            self.robot_walls(k);
            if let Some(h) = h {
                let r = &mut self.robots[k];
                r.vx_mm_s += (r.x_mm - c.x) / h;
                r.vy_mm_s += (r.y_mm - c.y) / h;
            }
        }
    }

    pub(super) fn cap_ball_speed(&mut self) {
        let b = &mut self.ball;
        if !(b.vx_mm_s.is_finite() && b.vy_mm_s.is_finite()) {
            b.vx_mm_s = 0.0;
            b.vy_mm_s = 0.0;
        }
        let max = self.params.max_ball_speed_mm_s as f64;
        let s2 = b.vx_mm_s * b.vx_mm_s + b.vy_mm_s * b.vy_mm_s;
        if max > 0.0 && s2 > max * max {
            let k = max / s2.sqrt();
            b.vx_mm_s *= k;
            b.vy_mm_s *= k;
        }
    }
}
