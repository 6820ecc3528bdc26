//! `vision` turns camera frames into [`Detections`]: colour segmentation, blob detection of
//! the ball and of each robot's two top patches, camera calibration from the field's
//! calibration marks, and a Kalman tracker per object.
//!
//! The markings it looks for are the contract in [`shared_types::markings`]. It is told the
//! image size, the field geometry and the team size, and nothing about the camera: the
//! mapping from pixels to the field (a homography plus radial distortion) is estimated from
//! the white calibration marks over the first frames ([`calib`]); until then every
//! detection is invalid and `calibrated` is 0.
//!
//! Per frame ([`Vision::process`]): classify pixels by a lookup table (hue behind a
//! chroma threshold, so a lighting gradient does not matter), join same-class pixels into
//! blobs ([`segment`]), refine each blob's centre to sub-pixel accuracy, map it to the field,
//! pair every team patch with the id patch at the right distance (robot centre: midpoint;
//! heading: team → id), and feed the ball and each robot slot to its tracker ([`track`]).
//!
//! Which pixels: while every object (the ball, each robot of both teams) is tracked and
//! was seen in the last frame, only the regions around the tracks' predictions
//! ([`roi`]) are segmented. The safety net is a rolling scan: each such frame also samples
//! one band of rows on a full search's coarse grid, the next band in the next frame
//! ([`VisionConfig::scan_every`]). The whole frame is searched instead while calibrating,
//! after a gap the trackers do not bridge, while any object is not tracked, when the scan
//! hits a pixel outside every region (something no track accounts for), every
//! [`VisionConfig::full_search_every`] frames, and — in the same frame — when an object is
//! not found whole in its region (a robot put elsewhere by the referee is found again in
//! the frame that shows it there). Once calibrated, a full search is
//! coarse first ([`VisionConfig::coarse_full_search`]): a sparse grid of pixels finds where
//! objects may be, and only regions around those are segmented, with the same result.
//! Everything is allocated in [`Vision::new`]; `process` never allocates and never panics on
//! any input: a frame of the wrong size or format, or one too cluttered to segment, counts
//! as a frame in which nothing was seen.

pub mod calib;
pub mod roi;
pub mod segment;
pub mod service;
pub mod track;

use shared_types::markings::{
    FOREIGN_PATCH_MIN_DISTANCE_MM, PATCH_LENGTH_MM, PATCH_PAIR_DISTANCE_MM, PATCH_WIDTH_MM,
};
use shared_types::{
    DetectedRobot, Detections, FieldGeometry, FrameHeader, BALL_RADIUS_MM, MAX_TEAM_SIZE,
    PIXEL_FORMAT_RGB8,
};

pub use calib::{Calibrator, CameraModel};
pub use segment::{ColourClass, Rect, Segmenter};
pub use track::{Track, TrackParams, TrackState};

use segment::Centroid;

/// Vision parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisionConfig {
    /// Image width the camera sends, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// The field (for the calibration marks).
    pub geometry: FieldGeometry,
    /// Robots per team (ids `0..team_size`).
    pub team_size: usize,
    /// Frames over which the calibration marks are collected once they are found.
    pub calibration_frames: u32,
    /// Frames a track is predicted without a measurement before it is dropped.
    pub max_frames_unseen: u8,
    /// The whole frame is searched at least once every this many frames, even while every
    /// object is found in its region (1: every frame).
    pub full_search_every: u32,
    /// While every object is found in its region, one band of rows is sampled on a full
    /// search's coarse grid as well, the next band in the next frame, so that every grid
    /// row is sampled once every this many frames; a hit outside every region makes that
    /// frame a full search. 0: no scan.
    pub scan_every: u32,
    /// A full search after calibration first classifies a sparse grid of pixels and then
    /// segments only the regions around what it found, grown so that every object there
    /// lies in them whole: the same detections as segmenting every pixel (tested), for a
    /// fraction of the pixels. `false`: every pixel is segmented.
    pub coarse_full_search: bool,
}

impl VisionConfig {
    /// A configuration with the default calibration and tracking settings.
    pub fn new(width: u32, height: u32, geometry: FieldGeometry, team_size: usize) -> Self {
        VisionConfig {
            width,
            height,
            geometry,
            team_size,
            ..Default::default()
        }
    }
}

impl Default for VisionConfig {
    fn default() -> Self {
        VisionConfig {
            width: shared_types::CAMERA_WIDTH_PX,
            height: shared_types::CAMERA_HEIGHT_PX,
            geometry: FieldGeometry::FIVE_A_SIDE,
            team_size: MAX_TEAM_SIZE,
            calibration_frames: 30,
            max_frames_unseen: 6,
            // The scan finds what a full search would within `scan_every` frames; the
            // periodic full search is the slow second net.
            full_search_every: 600,
            scan_every: 30,
            coarse_full_search: true,
        }
    }
}

/// Errors of [`Vision::new`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    /// A configuration value is out of range; the text names it.
    #[error("invalid vision config: {0}")]
    InvalidConfig(&'static str),
}

/// What happened to the last frame given to [`Vision::process`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameStatus {
    /// No frame yet.
    NoFrame,
    /// Segmented and used (for calibration or detection).
    Processed,
    /// The header's pixel format is not RGB8.
    WrongFormat,
    /// The header's width, height or stride does not match the configuration.
    WrongSize,
    /// The pixel buffer is shorter than the header says.
    ShortBuffer,
    /// Too many colour runs to segment (a garbage frame).
    TooCluttered,
}

/// Counters since start.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct VisionStats {
    /// Frames given to `process`.
    pub frames: u64,
    /// Frames rejected for their header or buffer size.
    pub rejected_frames: u64,
    /// Frames too cluttered to segment.
    pub cluttered_frames: u64,
    /// Frames used for calibration.
    pub calibration_frames: u64,
    /// Frames in which the calibration searched for the mark pattern.
    pub calibration_attempts: u32,
    /// Frames segmented whole (calibration frames included).
    pub full_searches: u64,
    /// Frames in which only the regions of interest were segmented.
    pub roi_frames: u64,
    /// Frames in which an object was not found in its region, so the whole frame was
    /// searched as well (counted in `full_searches`, not in `roi_frames`).
    pub roi_misses: u64,
    /// Full searches done coarse first ([`VisionConfig::coarse_full_search`]).
    pub coarse_searches: u64,
    /// Frames in which every object was found in its region but the scan hit a pixel
    /// outside every region, so the whole frame was searched as well (counted in
    /// `full_searches`, not in `roi_frames`).
    pub scan_hits: u64,
}

/// One robot as measured in the last frame (before tracking).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RobotMeasurement {
    /// Centre x, mm.
    pub x_mm: f64,
    /// Centre y, mm.
    pub y_mm: f64,
    /// Heading, rad.
    pub heading_rad: f64,
}

/// The raw measurements of the last processed frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Measurements {
    /// The ball centre, mm.
    pub ball: Option<[f64; 2]>,
    /// Our robots by id.
    pub ours: [Option<RobotMeasurement>; MAX_TEAM_SIZE],
    /// Opponents by id patch.
    pub theirs: [Option<RobotMeasurement>; MAX_TEAM_SIZE],
}

/// Chromatic blobs considered per frame.
const MAX_OBJECT_BLOBS: usize = 96;
/// Team–id pairs considered per frame.
const MAX_PAIRS: usize = 512;
/// Accepted blob area, as a fraction of the marking's area.
const AREA_RANGE: (f64, f64) = (0.4, 2.4);
/// Accepted error of the team-to-id patch distance, mm: below half the margin between a
/// robot's own pair distance and the nearest foreign patch.
const PAIR_TOLERANCE_MM: f64 =
    0.45 * (FOREIGN_PATCH_MIN_DISTANCE_MM - PATCH_PAIR_DISTANCE_MM) as f64;
/// The longest frame gap the trackers bridge, ns.
const MAX_DT_NS: u64 = 500_000_000;

/// A blob mapped to the field.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    class: ColourClass,
    world: [f64; 2],
}

impl Default for Candidate {
    fn default() -> Self {
        Candidate {
            class: ColourClass::None,
            world: [0.0; 2],
        }
    }
}

/// The coarse grid of a full search and of the scan.
#[derive(Debug, Clone, Copy)]
struct CoarseGrid {
    /// Pixels between samples, along rows and columns.
    step: usize,
    /// How far a region reaches past a hit: an object's farthest pixel from any of its
    /// pixels, plus the ring its refinement reads and a margin.
    grow: usize,
}

/// The coarse grid for `model` in a `w × h` image; `None` where the model has no scale.
fn coarse_grid(model: &CameraModel, w: usize, h: usize) -> Option<CoarseGrid> {
    // The lens's scale at the centre and the corners, pixels per millimetre.
    let mut scale = (f64::INFINITY, 0.0f64);
    let (cw, ch) = (w as f64 - 1.0, h as f64 - 1.0);
    for (u, v) in [
        (cw / 2.0, ch / 2.0),
        (0.0, 0.0),
        (cw, 0.0),
        (0.0, ch),
        (cw, ch),
    ] {
        let area = model.pixel_area_mm2(u, v).filter(|a| *a > 0.0)?;
        let px_per_mm = 1.0 / area.sqrt();
        scale = (scale.0.min(px_per_mm), scale.1.max(px_per_mm));
    }
    // Narrowest object: a patch's length; a grid step of two pixels less always puts a
    // sample on a pixel it covers whole.
    let narrowest = f64::from(PATCH_LENGTH_MM.min(2.0 * BALL_RADIUS_MM)) * scale.0;
    let step = (narrowest.floor() as usize).saturating_sub(2).clamp(1, 4);
    let largest = f64::from(
        PATCH_LENGTH_MM
            .hypot(PATCH_WIDTH_MM)
            .max(2.0 * BALL_RADIUS_MM),
    );
    // Clamped to the image, so that no sum can overflow on a degenerate model.
    let grow = ((largest * scale.1 * 1.2).ceil() as usize).min(w.max(h)) + 4;
    Some(CoarseGrid { step, grow })
}

/// A possible robot: team candidate, id candidate, cost.
#[derive(Debug, Clone, Copy, Default)]
struct Pair {
    team: u16,
    id: u16,
    cost: f32,
}

/// The vision pipeline. Build once, then [`Vision::process`] every frame.
pub struct Vision {
    config: VisionConfig,
    segmenter: Segmenter,
    calibrator: Calibrator,
    model: Option<CameraModel>,
    ball: Track,
    ours: [Track; MAX_TEAM_SIZE],
    theirs: [Track; MAX_TEAM_SIZE],
    last_capture_ns: Option<u64>,
    status: FrameStatus,
    stats: VisionStats,
    measurements: Measurements,
    blob_ids: Vec<u32>,
    dots: Vec<[f32; 2]>,
    candidates: Vec<Candidate>,
    pairs: Vec<Pair>,
    /// This frame's regions of interest (`rois[..roi_count]`): around the tracks, or a
    /// coarse full search's; none when every pixel is segmented.
    rois: [Rect; segment::MAX_RECTS],
    /// Coarse columns hit in the band being planned (coarse full search).
    band_hits: Vec<bool>,
    roi_count: usize,
    /// Frames since the last full search.
    since_full: u32,
    /// The band of rows the scan samples next (`0..scan_every`).
    scan_band: u32,
    /// The coarse grid of the fitted model, computed once when the model is fitted.
    grid: Option<CoarseGrid>,
}

impl Vision {
    /// Checks the configuration and allocates everything.
    pub fn new(config: VisionConfig) -> Result<Vision, VisionError> {
        use VisionError::InvalidConfig;
        if !(16..=4096).contains(&config.width) || !(16..=4096).contains(&config.height) {
            return Err(InvalidConfig("width and height must be in 16..=4096"));
        }
        if !(1..=MAX_TEAM_SIZE).contains(&config.team_size) {
            return Err(InvalidConfig("team_size must be in 1..=5"));
        }
        if !(1..=calib::MAX_CALIBRATION_FRAMES as u32).contains(&config.calibration_frames) {
            return Err(InvalidConfig("calibration_frames must be in 1..=240"));
        }
        if config.full_search_every == 0 {
            return Err(InvalidConfig("full_search_every must be at least 1"));
        }
        let g = &config.geometry;
        if !(g.length_mm.is_finite()
            && g.width_mm.is_finite()
            && g.length_mm > 0.0
            && g.width_mm > 0.0)
        {
            return Err(InvalidConfig(
                "geometry must have a positive length and width",
            ));
        }
        let (w, h) = (config.width as usize, config.height as usize);
        Ok(Vision {
            segmenter: Segmenter::new(w, h),
            calibrator: Calibrator::new(
                config.width,
                config.height,
                &config.geometry,
                config.calibration_frames as usize,
            ),
            model: None,
            ball: Track::new(TrackParams::BALL),
            ours: [Track::new(TrackParams::ROBOT); MAX_TEAM_SIZE],
            theirs: [Track::new(TrackParams::ROBOT); MAX_TEAM_SIZE],
            last_capture_ns: None,
            status: FrameStatus::NoFrame,
            stats: VisionStats::default(),
            measurements: Measurements::default(),
            blob_ids: vec![0; MAX_OBJECT_BLOBS.max(calib::MAX_CANDIDATES)],
            dots: vec![[0.0; 2]; calib::MAX_CANDIDATES],
            candidates: vec![Candidate::default(); MAX_OBJECT_BLOBS],
            pairs: vec![Pair::default(); MAX_PAIRS],
            rois: [Rect::default(); segment::MAX_RECTS],
            band_hits: vec![false; w],
            roi_count: 0,
            since_full: 0,
            scan_band: 0,
            grid: None,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &VisionConfig {
        &self.config
    }

    /// Whether the camera is calibrated.
    pub fn is_calibrated(&self) -> bool {
        self.model.is_some()
    }

    /// The fitted camera model, once calibrated.
    pub fn calibration(&self) -> Option<&CameraModel> {
        self.model.as_ref()
    }

    /// What happened to the last frame.
    pub fn last_status(&self) -> FrameStatus {
        self.status
    }

    /// Counters since start.
    pub fn stats(&self) -> VisionStats {
        let mut s = self.stats;
        s.calibration_attempts = self.calibrator.attempts;
        s
    }

    /// The raw measurements of the last processed frame (before tracking).
    pub fn measurements(&self) -> &Measurements {
        &self.measurements
    }

    /// Processes one frame. Fills everything but `stamp.recv_ns` and `stamp.publish_ns`.
    pub fn process(&mut self, header: &FrameHeader, pixels: &[u8]) -> Detections {
        self.stats.frames += 1;
        self.measurements = Measurements::default();
        let status = self.check(header, pixels.len());
        self.status = status;
        if status != FrameStatus::Processed {
            self.stats.rejected_frames += 1;
            self.coast(None);
            return self.output(header);
        }
        let dt = match self.last_capture_ns {
            Some(last) if header.capture_ns > last && header.capture_ns - last <= MAX_DT_NS => {
                Some((header.capture_ns - last) as f64 * 1e-9)
            }
            _ => None,
        };
        self.last_capture_ns = Some(header.capture_ns);
        let stride = header.stride_bytes as usize;

        let calibrating = self.model.is_none();
        self.segmenter.set_enabled(ColourClass::White, calibrating);
        if let Some(dt) = dt.filter(|_| self.roi_due()) {
            self.plan_rois(dt);
            let rois = &self.rois[..self.roi_count];
            let found = self.segmenter.segment_in(pixels, stride, rois).is_ok() && {
                self.detect(pixels, stride);
                self.all_found()
            };
            if !found {
                self.stats.roi_misses += 1;
            } else if self.scan_hits_stray(pixels, stride) {
                self.stats.scan_hits += 1;
            } else {
                self.stats.roi_frames += 1;
                self.since_full += 1;
                self.track(Some(dt));
                return self.output(header);
            }
        }
        self.roi_count = 0;
        self.since_full = 0;
        self.stats.full_searches += 1;
        if !calibrating && self.config.coarse_full_search && self.plan_coarse(pixels, stride) {
            let rois = &self.rois[..self.roi_count];
            if self.segmenter.segment_in(pixels, stride, rois).is_ok() {
                self.stats.coarse_searches += 1;
                self.detect(pixels, stride);
                self.track(dt);
                return self.output(header);
            }
            self.roi_count = 0;
        }
        if self.segmenter.segment(pixels, stride).is_err() {
            self.status = FrameStatus::TooCluttered;
            self.stats.cluttered_frames += 1;
            self.coast(dt);
            return self.output(header);
        }
        if calibrating {
            self.stats.calibration_frames += 1;
            let n = self.find_dots(pixels, stride);
            if let Some(model) = self.calibrator.feed(&self.dots[..n]) {
                let (w, h) = (self.config.width as usize, self.config.height as usize);
                self.grid = coarse_grid(&model, w, h);
                self.model = Some(model);
            }
            return self.output(header);
        }
        self.detect(pixels, stride);
        self.track(dt);
        self.output(header)
    }

    /// Whether this frame may be searched in regions only: calibrated, every object seen
    /// in the last frame, and the safety net's full search not due.
    fn roi_due(&self) -> bool {
        let team = self.config.team_size;
        self.model.is_some()
            && self.since_full + 1 < self.config.full_search_every
            && self.ball.is_seen()
            && self.ours[..team].iter().all(Track::is_seen)
            && self.theirs[..team].iter().all(Track::is_seen)
    }

    /// Every object's region at its prediction `dt` seconds after the last frame.
    fn plan_rois(&mut self, dt: f64) {
        self.roi_count = 0;
        let Some(model) = self.model else { return };
        let team = self.config.team_size;
        let objects = core::iter::once((&self.ball, roi::BALL_REACH_MM)).chain(
            self.ours[..team]
                .iter()
                .chain(&self.theirs[..team])
                .map(|t| (t, roi::ROBOT_REACH_MM)),
        );
        let (w, h) = (self.config.width, self.config.height);
        for (track, reach) in objects {
            let centre = track.predicted_position(dt);
            if let Some(r) = roi::rect_around(&model, centre, reach, w, h) {
                self.rois[self.roi_count] = r;
                self.roi_count += 1;
            }
        }
    }

    /// A coarse full search's regions: the pixels of a grid whose step is below the
    /// narrowest object's width are classified, and each cluster of hits in a band of
    /// rows becomes a region grown by the largest object's reach plus the ring its
    /// refinement reads, so that any object with a pixel on the grid lies in a region
    /// whole. `false` when that cannot be planned (too many regions, or no calibration):
    /// then every pixel is segmented.
    fn plan_coarse(&mut self, pixels: &[u8], stride: usize) -> bool {
        const BAND: usize = 16;
        let (w, h) = (self.config.width as usize, self.config.height as usize);
        let Some(CoarseGrid { step, grow }) = self.grid else {
            return false;
        };
        let mut n = 0;
        for band in (0..h).step_by(BAND) {
            let hits = &mut self.band_hits;
            hits.fill(false);
            let mut any = false;
            self.segmenter
                .sample(pixels, stride, step, band..band + BAND, |col, _| {
                    hits[col] = true;
                    any = true;
                });
            if !any {
                continue;
            }
            let rows = (band.saturating_sub(grow), (band + BAND + grow).min(h));
            // Clusters: hits closer than twice the reach share a region.
            let mut cluster: Option<(usize, usize)> = None;
            let coarse_cols = (step / 2..w).step_by(step).filter(|&c| hits[c]);
            for col in coarse_cols.chain([usize::MAX]) {
                cluster = match cluster {
                    Some((a, b)) if col != usize::MAX && col <= b + 2 * grow => Some((a, col)),
                    Some((a, b)) => {
                        if n == self.rois.len() {
                            return false;
                        }
                        self.rois[n] = Rect {
                            c0: a.saturating_sub(grow) as u16,
                            r0: rows.0 as u16,
                            c1: (b + 1 + grow).min(w) as u16,
                            r1: rows.1 as u16,
                        };
                        n += 1;
                        (col != usize::MAX).then_some((col, col))
                    }
                    None => (col != usize::MAX).then_some((col, col)),
                };
            }
        }
        self.roi_count = n;
        true
    }

    /// The safety net's scan: samples the next band of rows on the coarse grid and tells
    /// whether any hit lies outside every region of this frame.
    fn scan_hits_stray(&mut self, pixels: &[u8], stride: usize) -> bool {
        let h = self.config.height as usize;
        let every = self.config.scan_every;
        let (Some(CoarseGrid { step, .. }), true) = (self.grid, every > 0) else {
            return false;
        };
        let band = self.scan_band % every;
        self.scan_band = (band + 1) % every;
        let rows_per_band = h.div_ceil(every as usize);
        let first = band as usize * rows_per_band;
        let rois = &self.rois[..self.roi_count];
        let mut stray = false;
        self.segmenter.sample(
            pixels,
            stride,
            step,
            first..first + rows_per_band,
            |col, row| {
                stray |= !rois.iter().any(|r| r.contains(col, row));
            },
        );
        stray
    }

    /// Whether this frame's measurements hold every object.
    fn all_found(&self) -> bool {
        let team = self.config.team_size;
        let m = &self.measurements;
        m.ball.is_some()
            && m.ours[..team].iter().all(Option::is_some)
            && m.theirs[..team].iter().all(Option::is_some)
    }

    fn check(&self, header: &FrameHeader, len: usize) -> FrameStatus {
        if header.format != PIXEL_FORMAT_RGB8 {
            return FrameStatus::WrongFormat;
        }
        let row = self.config.width as u64 * 3;
        if header.width != self.config.width
            || header.height != self.config.height
            || (header.stride_bytes as u64) < row
        {
            return FrameStatus::WrongSize;
        }
        let needed = header.stride_bytes as u64 * (self.config.height as u64 - 1) + row;
        if (len as u64) < needed {
            return FrameStatus::ShortBuffer;
        }
        FrameStatus::Processed
    }

    /// Refines the blobs listed in `blob_ids[..n]` (labelled together, so that each one's
    /// ring excludes the others) and calls `f` with each centroid.
    fn refine_blobs(
        &mut self,
        n: usize,
        pixels: &[u8],
        stride: usize,
        mut f: impl FnMut(&mut Self, usize, Centroid),
    ) {
        for k in 0..n {
            self.segmenter.label(self.blob_ids[k] as usize, true);
        }
        for k in 0..n {
            let b = self.blob_ids[k] as usize;
            if let Some(c) = self.segmenter.refine(b, pixels, stride) {
                f(self, b, c);
            }
        }
        for k in 0..n {
            self.segmenter.label(self.blob_ids[k] as usize, false);
        }
    }

    /// White blobs shaped like a calibration mark; returns how many were written to `dots`.
    fn find_dots(&mut self, pixels: &[u8], stride: usize) -> usize {
        let mut n = 0;
        for (i, b) in self.segmenter.blobs().iter().enumerate() {
            if n >= calib::MAX_CANDIDATES {
                break;
            }
            if b.colour() != ColourClass::White {
                continue;
            }
            let (w, h) = (b.bbox_width(), b.bbox_height());
            let aspect = w.max(h) as f32 / w.min(h) as f32;
            let fill = b.count as f32 / (w * h) as f32;
            if (2..=80).contains(&b.count) && w <= 12 && h <= 12 && aspect <= 2.5 && fill >= 0.35 {
                self.blob_ids[n] = i as u32;
                n += 1;
            }
        }
        let mut found = 0;
        self.refine_blobs(n, pixels, stride, |me, _, c| {
            me.dots[found] = [c.u, c.v];
            found += 1;
        });
        found
    }

    /// Finds the ball and the robots of this frame into `measurements`. With regions of
    /// interest, a blob counts only if one region holds it whole with the ring its
    /// refinement reads (the others are still labelled, as in a full search, so that the
    /// rings of their neighbours are the same).
    fn detect(&mut self, pixels: &[u8], stride: usize) {
        self.measurements = Measurements::default();
        let Some(model) = self.model else { return };
        let mut n = 0;
        for (i, b) in self.segmenter.blobs().iter().enumerate() {
            if n >= MAX_OBJECT_BLOBS {
                break;
            }
            if b.colour().is_chromatic() && b.count >= 4 && b.count <= 4000 {
                self.blob_ids[n] = i as u32;
                n += 1;
            }
        }
        let ball_area = std::f64::consts::PI * (BALL_RADIUS_MM as f64).powi(2);
        let patch_area = (PATCH_LENGTH_MM * PATCH_WIDTH_MM) as f64;
        let mut count = 0;
        self.refine_blobs(n, pixels, stride, |me, b, c| {
            let blob = me.segmenter.blobs()[b];
            let rois = &me.rois[..me.roi_count];
            let (w, h) = (me.config.width as usize, me.config.height as usize);
            if !rois.is_empty() && !rois.iter().any(|r| r.holds(&blob, 2, w, h)) {
                return;
            }
            let (u, v) = (c.u as f64, c.v as f64);
            let (Some(world), Some(px_area)) = (model.unproject(u, v), model.pixel_area_mm2(u, v))
            else {
                return;
            };
            let expected = if blob.colour() == ColourClass::Ball {
                ball_area
            } else {
                patch_area
            };
            let ratio = blob.count as f64 * px_area / expected;
            if ratio >= AREA_RANGE.0
                && ratio <= AREA_RANGE.1
                && world[0].is_finite()
                && world[1].is_finite()
            {
                me.candidates[count] = Candidate {
                    class: blob.colour(),
                    world,
                };
                count += 1;
            }
        });
        self.find_ball(count);
        self.find_robots(count);
    }

    fn find_ball(&mut self, count: usize) {
        let predicted = self.ball.is_alive().then(|| self.ball.position());
        let mut best: Option<([f64; 2], f64)> = None;
        for c in &self.candidates[..count] {
            if c.class != ColourClass::Ball {
                continue;
            }
            // Nearest to the track if there is one; otherwise nearest to the field centre
            // (any choice is fine for a single ball).
            let anchor = predicted.unwrap_or([0.0, 0.0]);
            let d = (c.world[0] - anchor[0]).hypot(c.world[1] - anchor[1]);
            if best.is_none_or(|b| d < b.1) {
                best = Some((c.world, d));
            }
        }
        self.measurements.ball = best.map(|b| b.0);
    }

    fn find_robots(&mut self, count: usize) {
        let expected = PATCH_PAIR_DISTANCE_MM as f64;
        let mut np = 0;
        for t in 0..count {
            let ct = self.candidates[t];
            if !matches!(ct.class, ColourClass::OurTeam | ColourClass::TheirTeam) {
                continue;
            }
            for i in 0..count {
                let ci = self.candidates[i];
                if ci.class.id().is_none_or(|id| id >= self.config.team_size) {
                    continue;
                }
                let d = (ci.world[0] - ct.world[0]).hypot(ci.world[1] - ct.world[1]);
                let cost = (d - expected).abs();
                if cost <= PAIR_TOLERANCE_MM && np < MAX_PAIRS {
                    self.pairs[np] = Pair {
                        team: t as u16,
                        id: i as u16,
                        cost: cost as f32,
                    };
                    np += 1;
                }
            }
        }
        let pairs = &mut self.pairs[..np];
        pairs.sort_unstable_by(|a, b| a.cost.total_cmp(&b.cost));
        let mut used = [false; MAX_OBJECT_BLOBS];
        for p in pairs.iter() {
            let (t, i) = (p.team as usize, p.id as usize);
            if used[t] || used[i] {
                continue;
            }
            let (ct, ci) = (self.candidates[t], self.candidates[i]);
            let Some(id) = ci.class.id() else { continue };
            let slot = if ct.class == ColourClass::OurTeam {
                &mut self.measurements.ours[id]
            } else {
                &mut self.measurements.theirs[id]
            };
            if slot.is_some() {
                continue;
            }
            used[t] = true;
            used[i] = true;
            *slot = Some(RobotMeasurement {
                x_mm: (ct.world[0] + ci.world[0]) / 2.0,
                y_mm: (ct.world[1] + ci.world[1]) / 2.0,
                heading_rad: (ci.world[1] - ct.world[1]).atan2(ci.world[0] - ct.world[0]),
            });
        }
    }

    fn track(&mut self, dt: Option<f64>) {
        let max_unseen = self.config.max_frames_unseen;
        let m = self.measurements;
        self.ball.predict(dt);
        match m.ball {
            Some(p) => self.ball.update(p, 0.0, dt.is_some()),
            None => self.ball.miss(max_unseen),
        }
        for (tracks, meas) in [(&mut self.ours, &m.ours), (&mut self.theirs, &m.theirs)] {
            for (t, r) in tracks.iter_mut().zip(meas.iter()) {
                t.predict(dt);
                match r {
                    Some(r) => t.update([r.x_mm, r.y_mm], r.heading_rad, dt.is_some()),
                    None => t.miss(max_unseen),
                }
            }
        }
    }

    /// A frame in which nothing was seen.
    fn coast(&mut self, dt: Option<f64>) {
        let max_unseen = self.config.max_frames_unseen;
        for t in core::iter::once(&mut self.ball)
            .chain(self.ours.iter_mut())
            .chain(self.theirs.iter_mut())
        {
            t.predict(dt);
            t.miss(max_unseen);
        }
    }

    fn output(&self, header: &FrameHeader) -> Detections {
        let mut d = Detections::default();
        d.stamp.frame_no = header.frame_no;
        d.stamp.capture_ns = header.capture_ns;
        d.calibrated = self.model.is_some() as u8;
        if self.model.is_none() {
            return d;
        }
        if let Some(s) = self.ball.state() {
            d.ball.x_mm = s.x_mm as f32;
            d.ball.y_mm = s.y_mm as f32;
            d.ball.vx_mm_s = s.vx_mm_s as f32;
            d.ball.vy_mm_s = s.vy_mm_s as f32;
            d.ball.valid = 1;
            d.ball.frames_unseen = s.frames_unseen;
        }
        let team = self.config.team_size;
        for (out, tracks) in [(&mut d.ours, &self.ours), (&mut d.theirs, &self.theirs)] {
            for (id, (o, t)) in out.iter_mut().zip(tracks.iter()).enumerate().take(team) {
                o.id = id as u8;
                if let Some(s) = t.state() {
                    *o = DetectedRobot {
                        x_mm: s.x_mm as f32,
                        y_mm: s.y_mm as f32,
                        heading_rad: s.heading_rad as f32,
                        vx_mm_s: s.vx_mm_s as f32,
                        vy_mm_s: s.vy_mm_s as f32,
                        omega_rad_s: s.omega_rad_s as f32,
                        id: id as u8,
                        valid: 1,
                        frames_unseen: s.frames_unseen,
                        _reserved: 0,
                    };
                }
            }
        }
        d
    }
}
