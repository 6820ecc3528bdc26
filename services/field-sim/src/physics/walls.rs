//! The boundary: the field's polygon (walls, corner triangles, goal boxes, posts), the grid
//! of the walls a robot near each cell can touch, and the safety net that keeps every body
//! inside the outline.

use core::f64::consts::SQRT_2;

use shared_types::{FieldGeometry, ROBOT_SIZE_MM};

use super::{body_axes, sign, Bounds, Physics, Wall, EPS, HALF_DIAG, ROBOT_COUNT, V2, WALL_COUNT};

/// Margin (mm) a robot may be pushed by walls within one [`Physics::robot_walls`] before
/// the candidates of its starting cell no longer cover it (then every wall is checked).
pub(super) const WALL_GRID_SLACK_MM: f64 = 20.0;

/// For each cell of a grid over the field, the walls and vertices whose contact test in
/// [`Physics::robot_walls`] can pass for a robot centre anywhere in the cell (dilated by
/// [`WALL_GRID_SLACK_MM`]). Every other wall and vertex would be skipped by that test's
/// own early exits, so skipping them by the grid gives exactly the same result.
#[derive(Debug, Clone)]
pub(super) struct WallGrid {
    x0: f64,
    y0: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    /// Per cell: wall bits (low 16) and vertex bits (high 16).
    masks: Vec<u32>,
}

impl WallGrid {
    pub(super) fn build(
        bounds: &Bounds,
        walls: &[Wall; WALL_COUNT],
        vertices: &[V2; WALL_COUNT],
    ) -> WallGrid {
        let margin = 2.0 * HALF_DIAG + 10.0;
        let x0 = -(bounds.hl + bounds.depth) - margin;
        let y0 = -bounds.hw - margin;
        let w = 2.0 * (bounds.hl + bounds.depth + margin);
        let h = 2.0 * (bounds.hw + margin);
        let cell = (w.max(h) / 64.0).max(25.0);
        let nx = (w / cell).ceil() as usize;
        let ny = (h / cell).ceil() as usize;
        let mut masks = vec![0u32; nx * ny];
        let eps = 1e-6;
        let deep = ROBOT_SIZE_MM as f64;
        for iy in 0..ny {
            for ix in 0..nx {
                let slack = WALL_GRID_SLACK_MM + eps;
                let bx0 = x0 + ix as f64 * cell - slack;
                let by0 = y0 + iy as f64 * cell - slack;
                let bx1 = x0 + (ix + 1) as f64 * cell + slack;
                let by1 = y0 + (iy + 1) as f64 * cell + slack;
                let corners = [
                    V2::new(bx0, by0),
                    V2::new(bx1, by0),
                    V2::new(bx0, by1),
                    V2::new(bx1, by1),
                ];
                let mut m = 0u32;
                for (i, wall) in walls.iter().enumerate() {
                    if wall.len <= EPS {
                        continue;
                    }
                    // The test passes where -deep-HD < s < HD and -HD <= t <= len+HD: a
                    // rectangle in the wall's frame. Separating axes: dir, n, x, y.
                    let (s_lo, s_hi) = (-deep - HALF_DIAG - eps, HALF_DIAG + eps);
                    let (t_lo, t_hi) = (-HALF_DIAG - eps, wall.len + HALF_DIAG + eps);
                    let proj = |u: V2| {
                        corners
                            .iter()
                            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
                                let v = (*c - wall.a).dot(u);
                                (lo.min(v), hi.max(v))
                            })
                    };
                    let (sl, sh) = proj(wall.n);
                    let (tl, th) = proj(wall.dir);
                    if sh < s_lo || sl > s_hi || th < t_lo || tl > t_hi {
                        continue;
                    }
                    // The rectangle's own extent along x and y.
                    let rect = [
                        wall.a + wall.n * s_lo + wall.dir * t_lo,
                        wall.a + wall.n * s_lo + wall.dir * t_hi,
                        wall.a + wall.n * s_hi + wall.dir * t_lo,
                        wall.a + wall.n * s_hi + wall.dir * t_hi,
                    ];
                    let rx0 = rect.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
                    let rx1 = rect.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max);
                    let ry0 = rect.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
                    let ry1 = rect.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
                    if rx1 < bx0 || rx0 > bx1 || ry1 < by0 || ry0 > by1 {
                        continue;
                    }
                    m |= 1 << i;
                }
                for (i, v) in vertices.iter().enumerate() {
                    // The test passes where |v - c| < HD on both axes.
                    if v.x + HALF_DIAG + eps < bx0
                        || v.x - HALF_DIAG - eps > bx1
                        || v.y + HALF_DIAG + eps < by0
                        || v.y - HALF_DIAG - eps > by1
                    {
                        continue;
                    }
                    m |= 1 << (16 + i);
                }
                masks[iy * nx + ix] = m;
            }
        }
        WallGrid {
            x0,
            y0,
            inv_cell: 1.0 / cell,
            nx,
            ny,
            masks,
        }
    }

    /// The candidates at `p`; every wall and vertex outside the grid. (A point rounded into
    /// a neighbouring cell is still covered: the cells are dilated by the slack.)
    pub(super) fn candidates(&self, p: V2) -> u32 {
        let fx = (p.x - self.x0) * self.inv_cell;
        let fy = (p.y - self.y0) * self.inv_cell;
        if fx >= 0.0 && fy >= 0.0 && (fx as usize) < self.nx && (fy as usize) < self.ny {
            self.masks[fy as usize * self.nx + fx as usize]
        } else {
            u32::MAX
        }
    }
}

impl Physics {
    #[allow(clippy::type_complexity)]
    pub(super) fn build_boundary(
        g: &FieldGeometry,
    ) -> (Bounds, [V2; WALL_COUNT], [Wall; WALL_COUNT], [bool; 16]) {
        let hl = g.half_length_mm() as f64;
        let hw = g.half_width_mm() as f64;
        let c = (g.corner_mm as f64).clamp(0.0, hw.min(hl));
        let gw = (g.goal_width_mm as f64 / 2.0).clamp(0.0, hw - c);
        let d = (g.goal_depth_mm as f64).max(0.0);
        // Counter-clockwise, so the field is to the left of every wall.
        let v = [
            V2::new(-hl + c, -hw),
            V2::new(hl - c, -hw),
            V2::new(hl, -hw + c),
            V2::new(hl, -gw),
            V2::new(hl + d, -gw),
            V2::new(hl + d, gw),
            V2::new(hl, gw),
            V2::new(hl, hw - c),
            V2::new(hl - c, hw),
            V2::new(-hl + c, hw),
            V2::new(-hl, hw - c),
            V2::new(-hl, gw),
            V2::new(-hl - d, gw),
            V2::new(-hl - d, -gw),
            V2::new(-hl, -gw),
            V2::new(-hl, -hw + c),
        ];
        let mut walls = [Wall::default(); WALL_COUNT];
        for i in 0..WALL_COUNT {
            let a = v[i];
            let b = v[(i + 1) % WALL_COUNT];
            let e = b - a;
            let len = e.norm2().sqrt();
            let dir = if len > EPS { e * (1.0 / len) } else { V2::ZERO };
            walls[i] = Wall {
                a,
                dir,
                n: V2::new(-dir.y, dir.x),
                len,
            };
        }
        let mut reflex = [false; WALL_COUNT];
        for (i, r) in reflex.iter_mut().enumerate() {
            let prev = walls[(i + WALL_COUNT - 1) % WALL_COUNT].dir;
            let next = walls[i].dir;
            // A right turn on a counter-clockwise boundary: a corner sticking into the field.
            *r = prev.x * next.y - prev.y * next.x < -EPS;
        }
        let bounds = Bounds {
            hl,
            hw,
            gw,
            depth: d,
            corner: c,
        };
        (bounds, v, walls, reflex)
    }

    /// Keeps a point `margin` inside the field's outline (goal boxes included), ignoring the
    /// goal posts. A safety net only; contacts normally keep bodies inside.
    pub(super) fn clamp_inside(&self, p: V2, margin: f64) -> V2 {
        let Bounds {
            hl,
            hw,
            gw,
            depth: d,
            corner: c,
        } = self.bounds;
        let mut x = if p.x.is_finite() { p.x } else { 0.0 };
        let mut y = if p.y.is_finite() { p.y } else { 0.0 };
        let ymax = (hw - margin).max(0.0);
        y = y.clamp(-ymax, ymax);
        let xmax = if y.abs() <= gw - margin {
            hl + d - margin
        } else {
            hl - margin
        }
        .max(0.0);
        x = x.clamp(-xmax, xmax);
        // Corner triangles: |x| + |y| ≤ hl + hw − c − margin·√2.
        let excess = x.abs() + y.abs() - (hl + hw - c - margin * SQRT_2);
        if excess > 0.0 && x.abs() <= hl && c > 0.0 {
            x -= sign(x) * excess * 0.5;
            y -= sign(y) * excess * 0.5;
        }
        V2::new(x, y)
    }

    /// Safety net after every sub-step: non-finite state reset, centres inside the outline.
    pub(super) fn keep_inside(&mut self) {
        // Away from the boundary the clamp returns the point itself.
        let mut near = self.near_boundary_mask(0.0) & self.active;
        while near != 0 {
            let k = near.trailing_zeros() as usize;
            near &= near - 1;
            let p = self.clamp_inside(V2::new(self.robots[k].x_mm, self.robots[k].y_mm), 0.0);
            let r = &mut self.robots[k];
            r.x_mm = p.x;
            r.y_mm = p.y;
        }
        for k in 0..ROBOT_COUNT {
            if self.active & (1 << k) == 0 {
                continue;
            }
            let r = &mut self.robots[k];
            if !r.heading_rad.is_finite() {
                r.heading_rad = 0.0;
                self.axes[k] = body_axes(0.0);
            }
        }
        let b = V2::new(self.ball.x_mm, self.ball.y_mm);
        if self.near_boundary(b, 0.0) {
            let p = self.clamp_inside(b, 0.0);
            self.ball.x_mm = p.x;
            self.ball.y_mm = p.y;
        }
        self.cap_ball_speed();
    }
}
