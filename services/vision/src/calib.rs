//! Camera calibration from the frames alone.
//!
//! Model ([`CameraModel`]): a homography from the field plane (metres) to ideal normalised
//! image coordinates, then one radial distortion term `k1` about the image centre, in the
//! convention of [`shared_types::markings`] (normalised by half the image width). Nine
//! parameters; the calibration marks give up to fifteen points.
//!
//! Procedure ([`Calibrator`]):
//! 1. *Search*: in one frame, match the detected white dots to the known marks by RANSAC
//!    over a similarity (two dots against two marks). The only prior is the mounting
//!    convention: image columns grow with +x and rows with -y, within ±30°, which also
//!    breaks the mark pattern's 180° symmetry. The inliers seed a full fit.
//! 2. *Collect*: over the next N frames, assign dots to marks with the current model and
//!    keep each mark's position per frame.
//! 3. *Fit*: each mark's median position, then Levenberg–Marquardt on the nine parameters,
//!    dropping the worst mark while its residual is too large (a robot covering part of a
//!    dot moves its centroid). Too few marks, or a poor fit, restarts the search.
//!
//! Nothing here allocates after [`Calibrator::new`].

use nalgebra::{SMatrix, SVector};
use shared_types::{markings::lens_norm_px, FieldGeometry, CALIBRATION_MARK_COUNT};

/// Dots considered by the search (the most dot-like first).
pub const MAX_CANDIDATES: usize = 48;
/// Most frames the collection phase can use.
pub const MAX_CALIBRATION_FRAMES: usize = 240;
/// Fewest marks a final fit may use.
pub const MIN_MARKS: usize = 8;
/// A mark is dropped from the fit while its residual exceeds this, in pixels.
pub const OUTLIER_PX: f64 = 0.2;
/// Largest RMS residual of an accepted calibration, pixels.
pub const MAX_RMS_PX: f64 = 0.2;

/// The fitted camera: field millimetres to distorted pixels and back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// Homography from field metres to ideal normalised image coordinates, row-major,
    /// `h[8] == 1`.
    pub h: [f64; 9],
    h_inv: [f64; 9],
    /// Radial distortion coefficient (normalised coordinates, negative: barrel).
    pub k1: f64,
    /// Distortion centre (the image centre), pixels.
    pub centre: [f64; 2],
    /// Normalisation radius, pixels.
    pub norm_px: f64,
    /// RMS reprojection residual of the marks used, pixels.
    pub rms_px: f64,
    /// Marks the fit used.
    pub marks_used: u32,
}

impl CameraModel {
    fn from_params(p: &[f64; 9], centre: [f64; 2], norm_px: f64) -> Option<CameraModel> {
        let h = [p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], 1.0];
        let m = SMatrix::<f64, 3, 3>::from_row_slice(&h);
        let inv = m.try_inverse()?;
        let mut h_inv = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                h_inv[r * 3 + c] = inv[(r, c)];
            }
        }
        Some(CameraModel {
            h,
            h_inv,
            k1: p[8],
            centre,
            norm_px,
            rms_px: f64::NAN,
            marks_used: 0,
        })
    }

    fn params(&self) -> [f64; 9] {
        let h = &self.h;
        [h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], self.k1]
    }

    /// Where a field point appears, in continuous pixel coordinates.
    pub fn project(&self, x_mm: f64, y_mm: f64) -> [f64; 2] {
        project_params(
            &self.params(),
            x_mm / 1000.0,
            y_mm / 1000.0,
            self.centre,
            self.norm_px,
        )
    }

    /// The field point seen at continuous pixel coordinates, in millimetres.
    pub fn unproject(&self, u: f64, v: f64) -> Option<[f64; 2]> {
        let nx = (u - self.centre[0]) / self.norm_px;
        let ny = (v - self.centre[1]) / self.norm_px;
        let rd = (nx * nx + ny * ny).sqrt();
        let ratio = if rd > 1e-12 {
            undistort_radius(rd, self.k1)? / rd
        } else {
            1.0
        };
        let (ix, iy) = (nx * ratio, ny * ratio);
        let h = &self.h_inv;
        let w = h[6] * ix + h[7] * iy + h[8];
        if w.abs() < 1e-12 {
            return None;
        }
        let x = (h[0] * ix + h[1] * iy + h[2]) / w;
        let y = (h[3] * ix + h[4] * iy + h[5]) / w;
        Some([x * 1000.0, y * 1000.0])
    }

    /// Field area of one pixel near `(u, v)`, square millimetres.
    pub fn pixel_area_mm2(&self, u: f64, v: f64) -> Option<f64> {
        let a = self.unproject(u, v)?;
        let b = self.unproject(u + 1.0, v)?;
        let c = self.unproject(u, v + 1.0)?;
        Some(((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).abs())
    }
}

fn project_params(p: &[f64; 9], x: f64, y: f64, centre: [f64; 2], norm: f64) -> [f64; 2] {
    let w = p[6] * x + p[7] * y + 1.0;
    let ix = (p[0] * x + p[1] * y + p[2]) / w;
    let iy = (p[3] * x + p[4] * y + p[5]) / w;
    let f = 1.0 + p[8] * (ix * ix + iy * iy);
    [centre[0] + norm * ix * f, centre[1] + norm * iy * f]
}

/// Solves `ri * (1 + k1 ri²) = rd` for `ri` (Newton); `None` where the lens folds over.
fn undistort_radius(rd: f64, k1: f64) -> Option<f64> {
    let mut r = rd;
    for _ in 0..20 {
        let df = 1.0 + 3.0 * k1 * r * r;
        if df < 0.05 {
            return None;
        }
        let step = (r * (1.0 + k1 * r * r) - rd) / df;
        r -= step;
        if step.abs() < 1e-12 {
            break;
        }
    }
    (r.is_finite() && r >= 0.0).then_some(r)
}

/// One correspondence: a mark (field metres) and where it was seen (pixels).
#[derive(Debug, Clone, Copy, Default)]
struct Corr {
    world: [f64; 2],
    pixel: [f64; 2],
}

/// Least-squares homography (distortion ignored) from at least four correspondences.
fn dlt(corr: &[Corr], centre: [f64; 2], norm: f64) -> Option<[f64; 9]> {
    if corr.len() < 4 {
        return None;
    }
    let mut ata = SMatrix::<f64, 8, 8>::zeros();
    let mut atb = SVector::<f64, 8>::zeros();
    for c in corr {
        let (x, y) = (c.world[0], c.world[1]);
        let u = (c.pixel[0] - centre[0]) / norm;
        let v = (c.pixel[1] - centre[1]) / norm;
        let rows = [
            ([x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y], u),
            ([0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y], v),
        ];
        for (a, b) in rows {
            let a = SVector::<f64, 8>::from_row_slice(&a);
            ata += a * a.transpose();
            atb += a * b;
        }
    }
    let sol = ata.lu().solve(&atb)?;
    let mut p = [0.0; 9];
    p[..8].copy_from_slice(sol.as_slice());
    Some(p)
}

fn residual_px(p: &[f64; 9], c: &Corr, centre: [f64; 2], norm: f64) -> [f64; 2] {
    let q = project_params(p, c.world[0], c.world[1], centre, norm);
    [q[0] - c.pixel[0], q[1] - c.pixel[1]]
}

fn rms(p: &[f64; 9], corr: &[Corr], centre: [f64; 2], norm: f64) -> f64 {
    let mut s = 0.0;
    for c in corr {
        let r = residual_px(p, c, centre, norm);
        s += r[0] * r[0] + r[1] * r[1];
    }
    (s / corr.len().max(1) as f64).sqrt()
}

/// Levenberg–Marquardt on the nine parameters, minimising pixel residuals.
fn refine_lm(init: [f64; 9], corr: &[Corr], centre: [f64; 2], norm: f64) -> [f64; 9] {
    let mut p = init;
    let mut cost = rms(&p, corr, centre, norm);
    let mut lambda = 1e-3;
    for _ in 0..60 {
        let mut jtj = SMatrix::<f64, 9, 9>::zeros();
        let mut jtr = SVector::<f64, 9>::zeros();
        for c in corr {
            let r0 = residual_px(&p, c, centre, norm);
            let mut j = SMatrix::<f64, 2, 9>::zeros();
            for k in 0..9 {
                let step = 1e-7 * p[k].abs().max(1.0);
                let mut q = p;
                q[k] += step;
                let r1 = residual_px(&q, c, centre, norm);
                j[(0, k)] = (r1[0] - r0[0]) / step;
                j[(1, k)] = (r1[1] - r0[1]) / step;
            }
            let r = SVector::<f64, 2>::new(r0[0], r0[1]);
            jtj += j.transpose() * j;
            jtr += j.transpose() * r;
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj;
            for k in 0..9 {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(delta) = a.lu().solve(&(-jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let mut q = p;
            for k in 0..9 {
                q[k] += delta[k];
            }
            let c = rms(&q, corr, centre, norm);
            if c.is_finite() && c < cost {
                let gain = cost - c;
                p = q;
                cost = c;
                lambda = (lambda * 0.3).max(1e-9);
                improved = gain > 1e-9;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    p
}

/// A complex number for the similarity search.
#[derive(Debug, Clone, Copy)]
struct C(f64, f64);

impl C {
    fn sub(self, o: C) -> C {
        C(self.0 - o.0, self.1 - o.1)
    }
    fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn div(self, o: C) -> Option<C> {
        let d = o.0 * o.0 + o.1 * o.1;
        (d > 1e-12).then(|| {
            C(
                (self.0 * o.0 + self.1 * o.1) / d,
                (self.1 * o.0 - self.0 * o.1) / d,
            )
        })
    }
    fn abs(self) -> f64 {
        (self.0 * self.0 + self.1 * self.1).sqrt()
    }
}

enum Phase {
    Search,
    Collect { model: CameraModel, frame: usize },
    Done,
}

/// Calibrates over the first frames; see the module docs.
pub struct Calibrator {
    marks: [[f64; 2]; CALIBRATION_MARK_COUNT],
    width: f64,
    centre: [f64; 2],
    norm_px: f64,
    frames_needed: usize,
    phase: Phase,
    /// Per mark, per collection frame: the dot seen (NaN: not seen).
    samples: Vec<[f32; 2]>,
    scratch: Vec<f32>,
    corr: [Corr; CALIBRATION_MARK_COUNT],
    result: Option<CameraModel>,
    /// Frames in which a search for the mark pattern was tried.
    pub attempts: u32,
}

impl Calibrator {
    /// A calibrator for `width × height` images of `geometry`, collecting over `frames`
    /// frames (clamped to [`MAX_CALIBRATION_FRAMES`]).
    pub fn new(width: u32, height: u32, geometry: &FieldGeometry, frames: usize) -> Calibrator {
        let frames = frames.clamp(1, MAX_CALIBRATION_FRAMES);
        let mut marks = [[0.0; 2]; CALIBRATION_MARK_COUNT];
        for (m, g) in marks.iter_mut().zip(geometry.calibration_marks_mm()) {
            *m = [g[0] as f64 / 1000.0, g[1] as f64 / 1000.0];
        }
        Calibrator {
            marks,
            width: width as f64,
            centre: [width as f64 / 2.0, height as f64 / 2.0],
            norm_px: lens_norm_px(width) as f64,
            frames_needed: frames,
            phase: Phase::Search,
            samples: vec![[f32::NAN; 2]; CALIBRATION_MARK_COUNT * frames],
            scratch: vec![0.0; frames],
            corr: [Corr::default(); CALIBRATION_MARK_COUNT],
            result: None,
            attempts: 0,
        }
    }

    /// The calibration, once done.
    pub fn result(&self) -> Option<&CameraModel> {
        self.result.as_ref()
    }

    /// Takes one frame's dot centroids (pixels). Returns the model on the frame that
    /// completes the calibration.
    pub fn feed(&mut self, dots: &[[f32; 2]]) -> Option<CameraModel> {
        match self.phase {
            Phase::Done => None,
            Phase::Search => {
                self.attempts += 1;
                if let Some(model) = self.search(dots) {
                    self.samples.fill([f32::NAN; 2]);
                    self.phase = Phase::Collect { model, frame: 0 };
                }
                None
            }
            Phase::Collect { model, frame } => {
                self.collect(&model, frame, dots);
                let frame = frame + 1;
                if frame < self.frames_needed {
                    self.phase = Phase::Collect { model, frame };
                    return None;
                }
                match self.final_fit() {
                    Some(m) => {
                        self.result = Some(m);
                        self.phase = Phase::Done;
                        Some(m)
                    }
                    None => {
                        self.phase = Phase::Search;
                        None
                    }
                }
            }
        }
    }

    /// Nearest dot to a pixel position within `tol`.
    fn nearest(dots: &[[f32; 2]], p: [f64; 2], tol: f64) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (i, d) in dots.iter().enumerate() {
            let e = ((d[0] as f64 - p[0]).powi(2) + (d[1] as f64 - p[1]).powi(2)).sqrt();
            if e <= tol && best.is_none_or(|b| e < b.1) {
                best = Some((i, e));
            }
        }
        best
    }

    fn search(&mut self, dots: &[[f32; 2]]) -> Option<CameraModel> {
        let n = dots.len().min(MAX_CANDIDATES);
        if n < MIN_MARKS - 1 {
            return None;
        }
        let dots = &dots[..n];
        let tol = 0.025 * self.width;
        let field_len = (self.marks.iter().map(|m| m[0]).fold(0.0, f64::max)) * 2.0;
        // Pixels per metre of plausible views: the marks' span covers 25 % to 100 % of
        // the image width.
        let (s_min, s_max) = (0.25 * self.width / field_len, 1.0 * self.width / field_len);
        let max_angle = 30f64.to_radians();
        let q = |m: [f64; 2]| C(m[0], -m[1]);
        let mut best = (0usize, f64::INFINITY, C(0.0, 0.0), C(0.0, 0.0));
        for i in 0..n {
            for j in (i + 1)..n {
                let pi = C(dots[i][0] as f64, dots[i][1] as f64);
                let pj = C(dots[j][0] as f64, dots[j][1] as f64);
                let dp = pj.sub(pi);
                for a in 0..CALIBRATION_MARK_COUNT {
                    for b in 0..CALIBRATION_MARK_COUNT {
                        if a == b {
                            continue;
                        }
                        let qa = q(self.marks[a]);
                        let Some(scale) = dp.div(q(self.marks[b]).sub(qa)) else {
                            continue;
                        };
                        let s = scale.abs();
                        if s < s_min || s > s_max || scale.1.atan2(scale.0).abs() > max_angle {
                            continue;
                        }
                        let offset = pi.sub(scale.mul(qa));
                        let (mut count, mut err) = (0usize, 0.0f64);
                        for m in &self.marks {
                            let p = scale.mul(q(*m)).add(offset);
                            if let Some((_, e)) = Self::nearest(dots, [p.0, p.1], tol) {
                                count += 1;
                                err += e;
                            }
                        }
                        if count > best.0 || (count == best.0 && err < best.1) {
                            best = (count, err, scale, offset);
                        }
                    }
                }
            }
        }
        let (count, _, scale, offset) = best;
        if count < MIN_MARKS - 1 {
            return None;
        }
        // Inliers of the similarity seed a homography, then the full model.
        let mut k = 0;
        for m in &self.marks {
            let p = scale.mul(q(*m)).add(offset);
            if let Some((d, _)) = Self::nearest(dots, [p.0, p.1], tol) {
                self.corr[k] = Corr {
                    world: *m,
                    pixel: [dots[d][0] as f64, dots[d][1] as f64],
                };
                k += 1;
            }
        }
        let mut params = dlt(&self.corr[..k], self.centre, self.norm_px)?;
        params = refine_lm(params, &self.corr[..k], self.centre, self.norm_px);
        // Reassign with the better model and refit.
        for _ in 0..2 {
            let model = CameraModel::from_params(&params, self.centre, self.norm_px)?;
            k = 0;
            for m in &self.marks {
                let p = model.project(m[0] * 1000.0, m[1] * 1000.0);
                if let Some((d, _)) = Self::nearest(dots, p, 3.0) {
                    self.corr[k] = Corr {
                        world: *m,
                        pixel: [dots[d][0] as f64, dots[d][1] as f64],
                    };
                    k += 1;
                }
            }
            if k < MIN_MARKS - 1 {
                return None;
            }
            params = refine_lm(params, &self.corr[..k], self.centre, self.norm_px);
        }
        let mut model = CameraModel::from_params(&params, self.centre, self.norm_px)?;
        model.rms_px = rms(&params, &self.corr[..k], self.centre, self.norm_px);
        model.marks_used = k as u32;
        (model.rms_px < 1.0).then_some(model)
    }

    fn collect(&mut self, model: &CameraModel, frame: usize, dots: &[[f32; 2]]) {
        for (m, mark) in self.marks.iter().enumerate() {
            let p = model.project(mark[0] * 1000.0, mark[1] * 1000.0);
            if let Some((d, _)) = Self::nearest(dots, p, 2.0) {
                self.samples[m * self.frames_needed + frame] = dots[d];
            }
        }
    }

    fn median_of(&mut self, m: usize, axis: usize) -> Option<f64> {
        let n = self.frames_needed;
        let mut k = 0;
        for f in 0..n {
            let v = self.samples[m * n + f][axis];
            if v.is_finite() {
                self.scratch[k] = v;
                k += 1;
            }
        }
        if k < (n / 3).max(1) {
            return None;
        }
        let s = &mut self.scratch[..k];
        s.sort_unstable_by(f32::total_cmp);
        Some(if k % 2 == 1 {
            s[k / 2] as f64
        } else {
            (s[k / 2 - 1] as f64 + s[k / 2] as f64) / 2.0
        })
    }

    fn final_fit(&mut self) -> Option<CameraModel> {
        let mut k = 0;
        for m in 0..CALIBRATION_MARK_COUNT {
            let (Some(u), Some(v)) = (self.median_of(m, 0), self.median_of(m, 1)) else {
                continue;
            };
            self.corr[k] = Corr {
                world: self.marks[m],
                pixel: [u, v],
            };
            k += 1;
        }
        if k < MIN_MARKS {
            return None;
        }
        let mut params = dlt(&self.corr[..k], self.centre, self.norm_px)?;
        loop {
            params = refine_lm(params, &self.corr[..k], self.centre, self.norm_px);
            let mut worst = (0usize, 0.0f64);
            for (i, c) in self.corr[..k].iter().enumerate() {
                let r = residual_px(&params, c, self.centre, self.norm_px);
                let e = (r[0] * r[0] + r[1] * r[1]).sqrt();
                if e > worst.1 {
                    worst = (i, e);
                }
            }
            if worst.1 <= OUTLIER_PX || k <= MIN_MARKS {
                break;
            }
            self.corr.swap(worst.0, k - 1);
            k -= 1;
        }
        let mut model = CameraModel::from_params(&params, self.centre, self.norm_px)?;
        model.rms_px = rms(&params, &self.corr[..k], self.centre, self.norm_px);
        model.marks_used = k as u32;
        (model.rms_px <= MAX_RMS_PX).then_some(model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn synthetic(k1: f64) -> ([f64; 9], [f64; 2], f64) {
        // 0.246 px/mm, 320 px normalisation: 0.77 normalised units per metre, y flipped.
        let s = 0.246 * 1000.0 / 320.0;
        (
            [s, 0.01, 0.002, 0.005, -s, -0.003, 0.0, 0.0, k1],
            [320.0, 240.0],
            320.0,
        )
    }

    #[test]
    fn recovers_a_synthetic_camera_from_exact_marks() {
        let (truth, centre, norm) = synthetic(-0.03);
        let mut cal = Calibrator::new(640, 480, &FieldGeometry::FIVE_A_SIDE, 3);
        let mut dots = [[0.0f32; 2]; CALIBRATION_MARK_COUNT];
        for (d, m) in dots.iter_mut().zip(cal.marks) {
            let p = project_params(&truth, m[0], m[1], centre, norm);
            *d = [p[0] as f32, p[1] as f32];
        }
        // Shuffle the order and drop two (covered by robots).
        dots.swap(0, 7);
        dots.swap(3, 12);
        let seen = &dots[2..];
        let mut model = None;
        for _ in 0..4 {
            model = model.or(cal.feed(seen));
        }
        let model = model.expect("calibrated");
        assert!((model.k1 + 0.03).abs() < 1e-3, "k1 {}", model.k1);
        let p = model.project(1000.0, -800.0);
        let w = model.unproject(p[0], p[1]).unwrap();
        assert!((w[0] - 1000.0).abs() < 0.01 && (w[1] + 800.0).abs() < 0.01);
        let t = project_params(&truth, 1.2, 0.85, centre, norm);
        let e = model.project(1200.0, 850.0);
        assert!((t[0] - e[0]).abs() < 0.05 && (t[1] - e[1]).abs() < 0.05);
    }

    #[test]
    fn search_fails_cleanly_on_too_few_dots() {
        let mut cal = Calibrator::new(640, 480, &FieldGeometry::FIVE_A_SIDE, 3);
        for _ in 0..5 {
            assert!(cal.feed(&[[10.0, 10.0], [100.0, 50.0]]).is_none());
        }
        assert!(cal.result().is_none());
    }
}
