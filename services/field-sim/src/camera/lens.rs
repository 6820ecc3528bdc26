//! The camera's geometry: the orthographic top-down view through the lens, both ways, its
//! local jacobian, and the lighting gradient over the image.

/// The map between the field and the image: orthographic scale, then one radial distortion
/// term about the image centre (the convention of [`shared_types::markings`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct Lens {
    /// Image centre, pixels.
    pub centre: [f64; 2],
    /// Lens normalisation radius, pixels.
    pub norm_px: f64,
    /// Orthographic scale before distortion, pixels per millimetre.
    pub scale: f64,
    /// Radial distortion coefficient in normalised coordinates.
    pub k1: f64,
}

impl Lens {
    /// Where a field point appears in the image (continuous pixel coordinates).
    pub fn world_to_pixel(&self, x_mm: f64, y_mm: f64) -> [f64; 2] {
        let nx = self.scale * x_mm / self.norm_px;
        let ny = -self.scale * y_mm / self.norm_px;
        let f = 1.0 + self.k1 * (nx * nx + ny * ny);
        [
            self.centre[0] + self.norm_px * nx * f,
            self.centre[1] + self.norm_px * ny * f,
        ]
    }

    /// The field point seen at continuous pixel coordinates `(u, v)`.
    pub fn pixel_to_world(&self, u: f64, v: f64) -> [f64; 2] {
        let nx = (u - self.centre[0]) / self.norm_px;
        let ny = (v - self.centre[1]) / self.norm_px;
        let rd = (nx * nx + ny * ny).sqrt();
        let ratio = if rd > 1e-12 {
            undistort_radius(rd, self.k1).unwrap_or(rd) / rd
        } else {
            1.0
        };
        let ui = nx * ratio * self.norm_px;
        let vi = ny * ratio * self.norm_px;
        [ui / self.scale, -vi / self.scale]
    }

    /// Field displacement (mm) per pixel step along the columns (`[0]`) and along the rows
    /// (`[1]`) at the field point `(x, y)`: the inverse of the lens's jacobian there.
    pub fn world_per_pixel(&self, x_mm: f64, y_mm: f64) -> [[f64; 2]; 2] {
        let nx = self.scale * x_mm / self.norm_px;
        let ny = -self.scale * y_mm / self.norm_px;
        let f = 1.0 + self.k1 * (nx * nx + ny * ny);
        // d(pixel)/d(n) = norm_px · (f·I + 2·k1·n·nᵀ), d(n)/d(x, y) = scale/norm_px · diag(1, -1).
        let (a, b, d) = (
            f + 2.0 * self.k1 * nx * nx,
            2.0 * self.k1 * nx * ny,
            f + 2.0 * self.k1 * ny * ny,
        );
        // J = scale · [[a, -b], [b, -d]]; its inverse, column by column.
        let det = self.scale * self.scale * (b * b - a * d);
        if !(det.is_finite() && det.abs() > 1e-30) {
            let s = 1.0 / self.scale;
            return [[s, 0.0], [0.0, -s]];
        }
        let inv = [
            [-self.scale * d / det, self.scale * b / det],
            [-self.scale * b / det, self.scale * a / det],
        ];
        // Column step: d(x, y)/du = (inv[0][0], inv[1][0]); row step: (inv[0][1], inv[1][1]).
        [[inv[0][0], inv[1][0]], [inv[0][1], inv[1][1]]]
    }
}

/// The inverse lens near one pixel, to second order: the field point seen at pixel
/// offset `(du, dv)` from `(u0, v0)` is `at + cols·du + rows·dv + ½(cc·du² + 2·cr·du·dv +
/// rr·dv²)`. Its error is of third order: within 16 pixels of the centre it is at most
/// 0.06 mm, a seventieth of a pixel, even at the image's corners (tested), and it costs no
/// table read per pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LocalMap {
    pub at: [f64; 2],
    pub cols: [f64; 2],
    pub rows: [f64; 2],
    pub cc: [f64; 2],
    pub cr: [f64; 2],
    pub rr: [f64; 2],
}

impl LocalMap {
    /// The field point at pixel offset `(du, dv)`.
    pub fn at(&self, du: f64, dv: f64) -> [f64; 2] {
        std::array::from_fn(|i| {
            self.at[i]
                + self.cols[i] * du
                + self.rows[i] * dv
                + 0.5 * (self.cc[i] * du * du + 2.0 * self.cr[i] * du * dv + self.rr[i] * dv * dv)
        })
    }

    /// The same map with every coefficient taken through the linear map `f` (a turn into a
    /// shape's frame, say).
    pub fn map(&self, f: impl Fn([f64; 2]) -> [f64; 2]) -> LocalMap {
        LocalMap {
            at: f(self.at),
            cols: f(self.cols),
            rows: f(self.rows),
            cc: f(self.cc),
            cr: f(self.cr),
            rr: f(self.rr),
        }
    }
}

impl Lens {
    /// [`LocalMap`] of the inverse lens around pixel `(u0, v0)`, from central differences
    /// over ±`H` pixels (exact for a quadratic; the lens's higher terms are tiny there).
    pub fn local_map(&self, u0: f64, v0: f64) -> LocalMap {
        const H: f64 = 2.0;
        let w = |du: f64, dv: f64| self.pixel_to_world(u0 + du * H, v0 + dv * H);
        let (c, e, wst, n, s) = (
            w(0.0, 0.0),
            w(1.0, 0.0),
            w(-1.0, 0.0),
            w(0.0, -1.0),
            w(0.0, 1.0),
        );
        let (ne, nw, se, sw) = (w(1.0, -1.0), w(-1.0, -1.0), w(1.0, 1.0), w(-1.0, 1.0));
        let f = |g: &dyn Fn(usize) -> f64| -> [f64; 2] { [g(0), g(1)] };
        LocalMap {
            at: c,
            cols: f(&|i| (e[i] - wst[i]) / (2.0 * H)),
            rows: f(&|i| (s[i] - n[i]) / (2.0 * H)),
            cc: f(&|i| (e[i] - 2.0 * c[i] + wst[i]) / (H * H)),
            rr: f(&|i| (s[i] - 2.0 * c[i] + n[i]) / (H * H)),
            cr: f(&|i| (se[i] - ne[i] - sw[i] + nw[i]) / (4.0 * H * H)),
        }
    }
}

/// Solves `ri * (1 + k1 * ri²) = rd` for the ideal radius by Newton's method; `None` where
/// the lens folds over (no monotonic inverse).
pub(super) fn undistort_radius(rd: f64, k1: f64) -> Option<f64> {
    let mut r = rd;
    for _ in 0..30 {
        let f = r * (1.0 + k1 * r * r) - rd;
        let df = 1.0 + 3.0 * k1 * r * r;
        if df < 0.05 {
            return None;
        }
        let step = f / df;
        r -= step;
        if step.abs() < 1e-13 {
            break;
        }
    }
    let residual = r * (1.0 + k1 * r * r) - rd;
    (residual.abs() < 1e-9 && r >= 0.0).then_some(r)
}

/// The lighting gain, linear over the image: `base + per_col · col + per_row · row` at the
/// centre of pixel `(col, row)`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Light {
    pub base: f32,
    pub per_col: f32,
    pub per_row: f32,
}

impl Light {
    /// A gain that goes from `1 - gradient` to `1 + gradient` across an image of `centre *
    /// 2` pixels, growing along `angle_rad` (from +column towards +row).
    pub fn new(centre: [f64; 2], gradient: f64, angle_rad: f64) -> Light {
        let (sin_l, cos_l) = angle_rad.sin_cos();
        let reach = centre[0] * cos_l.abs() + centre[1] * sin_l.abs();
        let per_col = gradient * cos_l / reach;
        let per_row = gradient * sin_l / reach;
        let base = 1.0 + per_col * (0.5 - centre[0]) + per_row * (0.5 - centre[1]);
        Light {
            base: base as f32,
            per_col: per_col as f32,
            per_row: per_row as f32,
        }
    }

    /// The gain at the centre of pixel `(col, row)`.
    pub fn at(&self, col: usize, row: usize) -> f32 {
        self.base + self.per_col * col as f32 + self.per_row * row as f32
    }
}
