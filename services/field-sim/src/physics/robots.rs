//! Robot contacts: robot–robot by the separating-axis test, robot–wall by pushing corners
//! out of the walls' half-planes and posts out of the robot, relaxed over a few passes.

use core::f64::consts::SQRT_2;

use shared_types::ROBOT_SIZE_MM;

use super::walls::WALL_GRID_SLACK_MM;
use super::{
    sign, Bounds, Physics, CONSTRAINT_PASSES, EPS, HALF, HALF_DIAG, ROBOT_COUNT, V2, WALL_COUNT,
};

impl Physics {
    /// Relaxation over robot–robot and robot–wall contacts. After the first pass only pairs
    /// with a robot that moved in the previous pass, and walls against robots that a pair
    /// moved in this pass, are looked at again.
    ///
    /// Pairs are looked at row by row (`i` ascending, then `j > i` ascending) and walls robot
    /// by robot after them, each test on the positions as they are at that moment. The
    /// loops below skip only rows, pairs and robots whose test would fail: the first pass
    /// takes the pairs within reach from [`Self::near_rows`] (for robots not pushed yet in
    /// it), and the walls' first test from [`Self::near_boundary_mask`] (a robot's position
    /// changes only in its own wall test).
    pub(super) fn resolve_robot_contacts(&mut self) {
        let active = self.active;
        let above = |i: usize| active & !((2u16 << i) - 1);
        let mut dirty = active;
        for pass in 0..CONSTRAINT_PASSES {
            let mut pushed: u16 = 0;
            let rows = if pass == 0 {
                self.near_rows()
            } else {
                [0; ROBOT_COUNT]
            };
            // The rows to look at: in the first pass, those with a pair within reach (more
            // once something is pushed); after it, those of a dirty robot or with one above.
            let mut todo_rows = if pass == 0 {
                let mut m = 0u16;
                for (i, row) in rows.iter().enumerate() {
                    m |= ((row & above(i) != 0) as u16) << i;
                }
                m
            } else {
                let top = u16::BITS - dirty.leading_zeros();
                active & (dirty | ((1u16 << top.saturating_sub(1)) - 1))
            };
            while todo_rows != 0 {
                let i = todo_rows.trailing_zeros() as usize;
                todo_rows &= todo_rows - 1;
                // The pairs (i, j > i) to look at, in order of j: both active, one dirty.
                let mut todo = above(i);
                if dirty & (1 << i) == 0 {
                    todo &= dirty;
                }
                // Only those within reach: the others fail `separate_robots`' first test.
                let mut near = if pass == 0 && pushed & (1 << i) == 0 {
                    let moved = todo & pushed;
                    let mut near = rows[i] & todo & !moved;
                    if moved != 0 {
                        near |= self.near_mask(i, moved);
                    }
                    near
                } else {
                    self.near_mask(i, todo)
                };
                while near != 0 {
                    let j = near.trailing_zeros() as usize;
                    near &= near - 1;
                    if self.separate_robots(i, j) {
                        pushed |= (1 << i) | (1 << j);
                        // Robot i moved: the rest of its row from its new position.
                        near = self.near_mask(i, todo & !((2u16 << j) - 1));
                    }
                }
                if pass == 0 && pushed != 0 {
                    // Rows below may now reach a pushed robot.
                    todo_rows |= above(i);
                }
            }
            let mut check_walls = (dirty | pushed) & active & self.near_boundary_mask(HALF_DIAG);
            let mut walled: u16 = 0;
            while check_walls != 0 {
                let k = check_walls.trailing_zeros() as usize;
                check_walls &= check_walls - 1;
                let c0 = V2::new(self.robots[k].x_mm, self.robots[k].y_mm);
                if self.robot_walls_near(k, c0) {
                    walled |= 1 << k;
                }
            }
            dirty = pushed | walled;
            if dirty == 0 {
                break;
            }
        }
    }

    /// For every robot `i`, the active robots `j > i` closer than two circumradii to it on
    /// both axes, as bits: [`Self::near_mask`] of each row, computed without branches.
    fn near_rows(&self) -> [u16; ROBOT_COUNT] {
        let mut rows = [0u16; ROBOT_COUNT];
        for (i, row) in rows.iter_mut().enumerate() {
            let (xi, yi) = (self.robots[i].x_mm, self.robots[i].y_mm);
            let mut out = 0u16;
            for j in i + 1..ROBOT_COUNT {
                let r = &self.robots[j];
                let near = ((r.x_mm - xi).abs() < 2.0 * HALF_DIAG)
                    & ((r.y_mm - yi).abs() < 2.0 * HALF_DIAG);
                out |= (near as u16) << j;
            }
            *row = out & self.active;
        }
        rows
    }

    /// Bit `k` set: robot `k`'s centre passes [`Self::near_boundary`] with `reach` (with the
    /// circumradius, the first test of [`Self::robot_walls`]), for every slot at once.
    pub(super) fn near_boundary_mask(&self, reach: f64) -> u16 {
        let Bounds {
            hl, hw, corner: c, ..
        } = self.bounds;
        let r = reach + 1.0;
        let (lx, ly, ld) = (hl - r, hw - r, hl + hw - c - r * SQRT_2);
        let mut out = 0u16;
        for (k, robot) in self.robots.iter().enumerate() {
            let (ax, ay) = (robot.x_mm.abs(), robot.y_mm.abs());
            let inside = (ax < lx) & (ay < ly) & (ax + ay < ld);
            out |= (!inside as u16) << k;
        }
        out
    }

    /// The robots of `candidates` closer than two circumradii to robot `i` on both axes,
    /// exactly as the first test of [`Self::separate_robots`] computes it.
    fn near_mask(&self, i: usize, candidates: u16) -> u16 {
        if candidates == 0 {
            return 0;
        }
        let (xi, yi) = (self.robots[i].x_mm, self.robots[i].y_mm);
        // Branch-free over the slots from the lowest to the highest candidate, then masked.
        let first = candidates.trailing_zeros() as usize;
        let end = (u16::BITS - candidates.leading_zeros()) as usize;
        let mut out = 0u16;
        for (j, r) in self.robots[..end.min(ROBOT_COUNT)]
            .iter()
            .enumerate()
            .skip(first)
        {
            let near =
                ((r.x_mm - xi).abs() < 2.0 * HALF_DIAG) & ((r.y_mm - yi).abs() < 2.0 * HALF_DIAG);
            out |= (near as u16) << j;
        }
        out & candidates
    }

    /// Whether a body of radius `reach` at `p` may touch the boundary (false: certainly not).
    pub(super) fn near_boundary(&self, p: V2, reach: f64) -> bool {
        let Bounds {
            hl, hw, corner: c, ..
        } = self.bounds;
        let r = reach + 1.0;
        !(p.x.abs() < hl - r
            && p.y.abs() < hw - r
            && p.x.abs() + p.y.abs() < hl + hw - c - r * SQRT_2)
    }

    /// Separating-axis test of two squares; pushes them apart equally along the axis of
    /// least overlap. Returns whether they overlapped.
    fn separate_robots(&mut self, i: usize, j: usize) -> bool {
        let pi = V2::new(self.robots[i].x_mm, self.robots[i].y_mm);
        let pj = V2::new(self.robots[j].x_mm, self.robots[j].y_mm);
        let d = pj - pi;
        // Farther apart than two circumradii on one axis is farther apart in norm: the
        // same early exit, without the multiplications.
        if d.x.abs() >= 2.0 * HALF_DIAG || d.y.abs() >= 2.0 * HALF_DIAG {
            return false;
        }
        if d.norm2() >= 4.0 * HALF_DIAG * HALF_DIAG {
            return false;
        }
        let (aix, aiy) = self.axes[i];
        let (ajx, ajy) = self.axes[j];
        let mut best = f64::INFINITY;
        let mut best_n = V2::ZERO;
        for u in [aix, aiy, ajx, ajy] {
            let ri = HALF * (aix.dot(u).abs() + aiy.dot(u).abs());
            let rj = HALF * (ajx.dot(u).abs() + ajy.dot(u).abs());
            let dist = d.dot(u);
            let overlap = ri + rj - dist.abs();
            if overlap <= 0.0 {
                return false;
            }
            if overlap < best {
                best = overlap;
                best_n = if dist >= 0.0 { u } else { -u };
            }
        }
        let push = best_n * (0.5 * best);
        self.robots[i].x_mm -= push.x;
        self.robots[i].y_mm -= push.y;
        self.robots[j].x_mm += push.x;
        self.robots[j].y_mm += push.y;
        true
    }

    /// Pushes robot `k` out of the boundary: its corners out of the wall half-planes, then
    /// the boundary's vertices (goal posts) out of its square. Returns whether it moved.
    #[inline(always)]
    pub(super) fn robot_walls(&mut self, k: usize) -> bool {
        let c0 = V2::new(self.robots[k].x_mm, self.robots[k].y_mm);
        if !self.near_boundary(c0, HALF_DIAG) {
            return false;
        }
        self.robot_walls_near(k, c0)
    }

    /// [`Self::robot_walls`] for a robot at `c0` near the boundary.
    #[inline(never)]
    fn robot_walls_near(&mut self, k: usize, c0: V2) -> bool {
        let (ax, ay) = self.axes[k];
        let mut c = c0;
        let (hx, hy) = (ax * HALF, ay * HALF);
        let corners = [hx + hy, hx - hy, hy - hx, -hx - hy];
        let deep = ROBOT_SIZE_MM as f64;
        let candidates = self.wall_grid.candidates(c0);
        // Still within the slack of the starting cell: the grid's candidates cover `c`.
        let covered = |c: V2| {
            (c.x - c0.x).abs() <= WALL_GRID_SLACK_MM && (c.y - c0.y).abs() <= WALL_GRID_SLACK_MM
        };
        let mut i = 0;
        while i < WALL_COUNT {
            if covered(c) {
                // Straight to the next candidate wall.
                let rest = (candidates & 0xFFFF) >> i;
                if rest == 0 {
                    break;
                }
                i += rest.trailing_zeros() as usize;
            }
            let w = &self.walls[i];
            i += 1;
            if w.len <= EPS {
                continue;
            }
            let rel = c - w.a;
            let s = rel.dot(w.n);
            if s >= HALF_DIAG || s <= -deep - HALF_DIAG {
                continue;
            }
            let t = rel.dot(w.dir);
            if t < -HALF_DIAG || t > w.len + HALF_DIAG {
                continue;
            }
            // Deepest corner behind this wall, within its extent.
            let mut pen = 0.0;
            for o in &corners {
                let sc = s + o.dot(w.n);
                if sc >= 0.0 || sc <= -deep || -sc <= pen {
                    continue;
                }
                let tc = t + o.dot(w.dir);
                if (0.0..=w.len).contains(&tc) {
                    pen = -sc;
                }
            }
            if pen > 0.0 {
                c += w.n * pen;
            }
        }
        let mut i = 0;
        while i < WALL_COUNT {
            if covered(c) {
                let rest = (candidates >> 16) >> i;
                if rest == 0 {
                    break;
                }
                i += rest.trailing_zeros() as usize;
            }
            let v = &self.vertices[i];
            i += 1;
            let dv = *v - c;
            if dv.x.abs() >= HALF_DIAG || dv.y.abs() >= HALF_DIAG {
                continue;
            }
            let lx = dv.dot(ax);
            let ly = dv.dot(ay);
            if lx.abs() < HALF && ly.abs() < HALF {
                let px = HALF - lx.abs();
                let py = HALF - ly.abs();
                if px <= py {
                    c -= ax * (sign(lx) * px);
                } else {
                    c -= ay * (sign(ly) * py);
                }
            }
        }
        self.robots[k].x_mm = c.x;
        self.robots[k].y_mm = c.y;
        c != c0
    }
}
