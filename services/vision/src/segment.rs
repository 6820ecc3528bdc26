//! Colour segmentation and connected components.
//!
//! Every pixel is classified by a lookup table indexed by its colour quantised to 6 bits a
//! channel. Chromatic classes are decided by hue, which a brightness gradient does not move,
//! behind a chroma and a saturation threshold; white by low chroma and high brightness.
//! A frame is segmented whole or only inside a few rectangles ([`Segmenter::segment_in`]):
//! each row's part inside them is classified into a class buffer first (one table look-up
//! per pixel, no branch), then that buffer is cut into horizontal runs of one class,
//! skipping background eight pixels at a time, and runs that touch (8-connected) are
//! joined by union-find into blobs. A blob's position is then refined to sub-pixel
//! accuracy by a weighted centroid over the blob and the ring of pixels around it, with
//! weights proportional to how much of each pixel the marking covers (see
//! [`Segmenter::refine`]). All buffers are allocated once, in [`Segmenter::new`].

use shared_types::markings::{Rgb, BALL_RGB, ID_PATCH_RGB, LINE_RGB, OUR_TEAM_RGB, THEIR_TEAM_RGB};
use shared_types::MAX_TEAM_SIZE;

/// A colour class of the segmentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ColourClass {
    /// Anything else: floor, robot tops, surroundings, mixed pixels.
    None = 0,
    /// Lines and calibration marks.
    White = 1,
    /// The orange ball.
    Ball = 2,
    /// Our team patch (blue).
    OurTeam = 3,
    /// The opponents' team patch (yellow).
    TheirTeam = 4,
    /// Id patch 0 (red).
    Id0 = 5,
    /// Id patch 1 (green).
    Id1 = 6,
    /// Id patch 2 (cyan).
    Id2 = 7,
    /// Id patch 3 (violet).
    Id3 = 8,
    /// Id patch 4 (magenta).
    Id4 = 9,
}

/// Number of colour classes.
pub const CLASS_COUNT: usize = 10;

impl ColourClass {
    /// From the table value; unknown values are `None`.
    pub fn from_u8(v: u8) -> ColourClass {
        match v {
            1 => ColourClass::White,
            2 => ColourClass::Ball,
            3 => ColourClass::OurTeam,
            4 => ColourClass::TheirTeam,
            5 => ColourClass::Id0,
            6 => ColourClass::Id1,
            7 => ColourClass::Id2,
            8 => ColourClass::Id3,
            9 => ColourClass::Id4,
            _ => ColourClass::None,
        }
    }

    /// The robot id of an id-patch class.
    pub fn id(self) -> Option<usize> {
        let v = self as u8;
        (ColourClass::Id0 as u8..=ColourClass::Id4 as u8)
            .contains(&v)
            .then(|| (v - ColourClass::Id0 as u8) as usize)
    }

    /// Whether this is a chromatic class (ball or a patch).
    pub fn is_chromatic(self) -> bool {
        self as u8 >= ColourClass::Ball as u8
    }
}

/// Minimum chroma (max - min channel) of a chromatic pixel.
pub const CHROMA_MIN: f32 = 30.0;
/// Minimum saturation (chroma / max channel) of a chromatic pixel.
pub const SATURATION_MIN: f32 = 0.35;
/// Largest hue distance to a class's reference hue, degrees.
pub const HUE_TOLERANCE_DEG: f32 = 25.0;
/// Minimum mean brightness of a white pixel.
pub const WHITE_MIN: f32 = 125.0;
/// Largest chroma of a white pixel.
pub const WHITE_CHROMA_MAX: f32 = 40.0;
/// Chroma that sensor noise alone gives a neutral pixel (about 1.7 σ for σ = 4); the weight
/// of a pixel in a chromatic centroid is its chroma above this.
pub const CHROMA_NOISE_FLOOR: f32 = 7.0;

/// Hue of a colour in degrees, [0, 360), and its chroma.
pub fn hue_chroma(r: f32, g: f32, b: f32) -> (f32, f32) {
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let c = max - min;
    if c <= 0.0 {
        return (0.0, 0.0);
    }
    let h = if max == r {
        ((g - b) / c).rem_euclid(6.0)
    } else if max == g {
        (b - r) / c + 2.0
    } else {
        (r - g) / c + 4.0
    };
    (h * 60.0, c)
}

fn rgb_hue(c: Rgb) -> f32 {
    hue_chroma(c[0] as f32, c[1] as f32, c[2] as f32).0
}

fn hue_distance(a: f32, b: f32) -> f32 {
    let d = (a - b).abs() % 360.0;
    d.min(360.0 - d)
}

/// Classifies one colour (the rule the lookup table is built from).
pub fn classify(r: f32, g: f32, b: f32) -> ColourClass {
    let max = r.max(g).max(b);
    let (hue, chroma) = hue_chroma(r, g, b);
    if chroma >= CHROMA_MIN && chroma >= SATURATION_MIN * max {
        let mut refs: [(f32, ColourClass); 3 + MAX_TEAM_SIZE] = [
            (rgb_hue(BALL_RGB), ColourClass::Ball),
            (rgb_hue(OUR_TEAM_RGB), ColourClass::OurTeam),
            (rgb_hue(THEIR_TEAM_RGB), ColourClass::TheirTeam),
            (0.0, ColourClass::Id0),
            (0.0, ColourClass::Id1),
            (0.0, ColourClass::Id2),
            (0.0, ColourClass::Id3),
            (0.0, ColourClass::Id4),
        ];
        for (i, c) in ID_PATCH_RGB.iter().enumerate() {
            refs[3 + i].0 = rgb_hue(*c);
        }
        let mut best = (f32::INFINITY, ColourClass::None);
        for (h, class) in refs {
            let d = hue_distance(hue, h);
            if d < best.0 {
                best = (d, class);
            }
        }
        if best.0 <= HUE_TOLERANCE_DEG {
            return best.1;
        }
        return ColourClass::None;
    }
    let lum = (r + g + b) / 3.0;
    let white_ok = LINE_RGB.iter().all(|&v| v as f32 >= WHITE_MIN);
    if white_ok && chroma <= WHITE_CHROMA_MAX && lum >= WHITE_MIN {
        return ColourClass::White;
    }
    ColourClass::None
}

/// Bits kept per channel by the lookup table.
const LUT_BITS: u32 = 6;
const LUT_SHIFT: u32 = 8 - LUT_BITS;
/// Entries of the lookup table.
const LUT_LEN: usize = 1 << (3 * LUT_BITS);

/// A rectangle of the image: columns `c0..c1`, rows `r0..r1` (ends exclusive).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rect {
    /// First column.
    pub c0: u16,
    /// First row.
    pub r0: u16,
    /// One past the last column.
    pub c1: u16,
    /// One past the last row.
    pub r1: u16,
}

impl Rect {
    /// Whether pixel `(col, row)` lies inside.
    pub fn contains(&self, col: usize, row: usize) -> bool {
        (self.c0 as usize..self.c1 as usize).contains(&col)
            && (self.r0 as usize..self.r1 as usize).contains(&row)
    }

    /// Whether the rectangle holds blob `b`'s bounding box grown by `grow` pixels on every
    /// side (a blob whose grown box reaches past the rectangle may be cut off by it); a
    /// side on the border of the `width × height` image cuts nothing off.
    pub fn holds(&self, b: &Blob, grow: u16, width: usize, height: usize) -> bool {
        (self.c0 == 0 || b.c0 >= self.c0.saturating_add(grow))
            && (self.r0 == 0 || b.r0 >= self.r0.saturating_add(grow))
            && (self.c1 as usize >= width || (b.c1 as usize + grow as usize) < self.c1 as usize)
            && (self.r1 as usize >= height || (b.r1 as usize + grow as usize) < self.r1 as usize)
    }
}

/// Rectangles [`Segmenter::segment_in`] takes at most (more are ignored).
pub const MAX_RECTS: usize = 32;

/// One horizontal run of same-class pixels.
#[derive(Debug, Clone, Copy, Default)]
struct Run {
    row: u16,
    start: u16,
    /// One past the last pixel.
    end: u16,
    class: u8,
    /// Union-find parent (a run index).
    parent: u32,
    /// Blob index once resolved, `u32::MAX` if the blob table was full.
    blob: u32,
    /// Next run of the same blob (linked list), `u32::MAX` at the end.
    next: u32,
}

/// A connected component of one class.
#[derive(Debug, Clone, Copy, Default)]
pub struct Blob {
    /// Its class.
    pub class: u8,
    /// Pixels.
    pub count: u32,
    /// Bounding box, columns `[c0, c1]`, rows `[r0, r1]` (inclusive).
    pub c0: u16,
    /// See `c0`.
    pub c1: u16,
    /// See `c0`.
    pub r0: u16,
    /// See `c0`.
    pub r1: u16,
    first_run: u32,
}

impl Blob {
    /// Bounding box width.
    pub fn bbox_width(&self) -> u32 {
        (self.c1 - self.c0) as u32 + 1
    }
    /// Bounding box height.
    pub fn bbox_height(&self) -> u32 {
        (self.r1 - self.r0) as u32 + 1
    }
    /// The class as an enum.
    pub fn colour(&self) -> ColourClass {
        ColourClass::from_u8(self.class)
    }
}

/// A blob's refined position.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Centroid {
    /// Column, continuous (pixel centres at `col + 0.5`).
    pub u: f32,
    /// Row, continuous.
    pub v: f32,
    /// Sum of weights: coverage-weighted area in units of the weight.
    pub mass: f32,
}

/// Why a frame could not be segmented.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmentError {
    /// More runs than the preallocated table holds (a garbage or cluttered frame).
    TooManyRuns,
}

/// The segmenter, sized for one image size.
pub struct Segmenter {
    width: usize,
    height: usize,
    /// The class of every quantised colour.
    table: Box<[u8; LUT_LEN]>,
    /// `table` with the disabled classes as background: what a frame is classified by.
    lut: Box<[u8; LUT_LEN]>,
    enabled: [bool; CLASS_COUNT],
    /// One row's classes, by column.
    classes: Vec<u8>,
    runs: Vec<Run>,
    run_count: usize,
    blobs: Vec<Blob>,
    blob_count: usize,
    /// Blob label per pixel (blob index + 1) while refining, else 0.
    labels: Vec<u16>,
    /// Blobs dropped because the blob table was full, in the last frame.
    pub dropped_blobs: u32,
}

/// Runs a frame can hold.
pub const MAX_RUNS: usize = 40_000;
/// Blobs a frame can hold.
pub const MAX_BLOBS: usize = 8_000;

impl Segmenter {
    /// Preallocates everything for `width × height` images.
    pub fn new(width: usize, height: usize) -> Segmenter {
        let mut table = Box::new([0u8; LUT_LEN]);
        let step = (1u32 << LUT_SHIFT) as f32;
        for (i, slot) in table.iter_mut().enumerate() {
            let q = |shift: u32| {
                ((i >> shift) & ((1 << LUT_BITS) - 1)) as f32 * step + (step - 1.0) / 2.0
            };
            let (r, g, b) = (q(2 * LUT_BITS), q(LUT_BITS), q(0));
            *slot = classify(r, g, b) as u8;
        }
        Segmenter {
            width,
            height,
            lut: table.clone(),
            table,
            enabled: [true; CLASS_COUNT],
            classes: vec![0; width],
            runs: vec![Run::default(); MAX_RUNS],
            run_count: 0,
            blobs: vec![Blob::default(); MAX_BLOBS],
            blob_count: 0,
            labels: vec![0; width * height],
            dropped_blobs: 0,
        }
    }

    /// Chooses which classes form blobs (the rest count as background). A change rewrites
    /// the lookup table once (at the end of calibration, not per frame).
    pub fn set_enabled(&mut self, class: ColourClass, on: bool) {
        let c = class as usize;
        if class == ColourClass::None || self.enabled[c] == on {
            return;
        }
        self.enabled[c] = on;
        let enabled = self.enabled;
        for (l, &t) in self.lut.iter_mut().zip(self.table.iter()) {
            *l = if enabled[t as usize % CLASS_COUNT] {
                t
            } else {
                0
            };
        }
    }

    /// The class of one pixel by the lookup table (disabled classes are not applied).
    #[inline]
    pub fn class_of(&self, r: u8, g: u8, b: u8) -> u8 {
        self.table[lut_index(r, g, b)]
    }

    /// Classifies only every `step`-th pixel of every `step`-th row, from `(step / 2,
    /// step / 2)`, and calls `hit(col, row)` for each one of an enabled class: the coarse
    /// pass of a full search. The caller has checked the sizes.
    pub fn sample(
        &self,
        pixels: &[u8],
        stride: usize,
        step: usize,
        rows: std::ops::Range<usize>,
        mut hit: impl FnMut(usize, usize),
    ) {
        let step = step.max(1);
        let first = rows.start + (step / 2 + step - rows.start % step) % step;
        for row in (first..rows.end.min(self.height)).step_by(step) {
            let line = &pixels[row * stride..row * stride + self.width * 3];
            for (k, px) in line[step / 2 * 3..]
                .chunks_exact(3)
                .step_by(step)
                .enumerate()
            {
                if self.lut[lut_index(px[0], px[1], px[2])] != 0 {
                    hit(step / 2 + k * step, row);
                }
            }
        }
    }

    /// The blobs of the last segmented frame.
    pub fn blobs(&self) -> &[Blob] {
        &self.blobs[..self.blob_count]
    }

    /// Segments one whole frame. `pixels` holds `height` rows of `stride` bytes, RGB8; the
    /// caller has checked the sizes.
    pub fn segment(&mut self, pixels: &[u8], stride: usize) -> Result<(), SegmentError> {
        let all = Rect {
            c0: 0,
            r0: 0,
            c1: self.width as u16,
            r1: self.height as u16,
        };
        self.segment_in(pixels, stride, &[all])
    }

    /// Segments the parts of a frame inside `rects` (clipped to the image; overlapping
    /// ones are joined, so no pixel is classified twice); everything outside is
    /// background. Sizes as for [`Segmenter::segment`].
    pub fn segment_in(
        &mut self,
        pixels: &[u8],
        stride: usize,
        rects: &[Rect],
    ) -> Result<(), SegmentError> {
        self.run_count = 0;
        self.blob_count = 0;
        self.dropped_blobs = 0;
        // The rectangles clipped to the image and ordered by first column, so that each
        // row's spans come out left to right.
        let mut sorted = [Rect::default(); MAX_RECTS];
        let mut n = 0;
        for r in rects.iter().take(MAX_RECTS) {
            let c = Rect {
                c0: r.c0,
                r0: r.r0,
                c1: r.c1.min(self.width as u16),
                r1: r.r1.min(self.height as u16),
            };
            if c.c0 < c.c1 && c.r0 < c.r1 {
                sorted[n] = c;
                n += 1;
            }
        }
        let sorted = &mut sorted[..n];
        sorted.sort_unstable_by_key(|r| r.c0);
        let (row0, row1) = sorted.iter().fold((usize::MAX, 0), |(a, b), r| {
            (a.min(r.r0 as usize), b.max(r.r1 as usize))
        });
        let mut prev_start = 0usize;
        for row in row0..row1 {
            let row_start = self.run_count;
            let line = &pixels[row * stride..row * stride + self.width * 3];
            // Each region's span of the next row is a new stream of a few cache lines,
            // which the hardware prefetcher would find late: ask for it while this row is
            // classified.
            if let Some(next) = pixels.get((row + 1) * stride..(row + 1) * stride + self.width * 3)
            {
                for r in sorted
                    .iter()
                    .filter(|r| (r.r0 as usize..r.r1 as usize).contains(&(row + 1)))
                {
                    prefetch(&next[r.c0 as usize * 3..r.c1 as usize * 3]);
                }
            }
            // The union of the rectangles' column ranges on this row, span by span.
            let mut span: Option<(usize, usize)> = None;
            for r in sorted.iter() {
                if !(r.r0 as usize..r.r1 as usize).contains(&row) {
                    continue;
                }
                let (a, b) = (r.c0 as usize, r.c1 as usize);
                span = match span {
                    Some((s, e)) if a <= e => Some((s, e.max(b))),
                    Some((s, e)) => {
                        self.segment_span(line, row, s, e)?;
                        Some((a, b))
                    }
                    None => Some((a, b)),
                };
            }
            if let Some((s, e)) = span {
                self.segment_span(line, row, s, e)?;
            }
            self.join_rows(prev_start, row_start, self.run_count);
            prev_start = row_start;
        }
        self.collect_blobs();
        Ok(())
    }

    /// Classifies columns `c0..c1` of one row and appends their runs.
    fn segment_span(
        &mut self,
        line: &[u8],
        row: usize,
        c0: usize,
        c1: usize,
    ) -> Result<(), SegmentError> {
        let classes = &mut self.classes[c0..c1];
        classify_span(&self.lut, &line[c0 * 3..c1 * 3], classes);
        let mut i = 0;
        loop {
            // Background, eight pixels at a time, then one by one.
            while let Some(w) = classes.get(i..i + 8) {
                if w != [0u8; 8] {
                    break;
                }
                i += 8;
            }
            while i < classes.len() && classes[i] == 0 {
                i += 1;
            }
            let Some(&class) = classes.get(i) else {
                return Ok(());
            };
            let start = i;
            while i < classes.len() && classes[i] == class {
                i += 1;
            }
            if self.run_count >= MAX_RUNS {
                return Err(SegmentError::TooManyRuns);
            }
            let k = self.run_count;
            self.runs[k] = Run {
                row: row as u16,
                start: (c0 + start) as u16,
                end: (c0 + i) as u16,
                class,
                parent: k as u32,
                blob: u32::MAX,
                next: u32::MAX,
            };
            self.run_count += 1;
        }
    }

    /// Unites the runs of one row with the 8-connected, same-class runs of the row above.
    fn join_rows(&mut self, prev: usize, cur: usize, end: usize) {
        if prev == cur {
            return;
        }
        let mut p = prev;
        for c in cur..end {
            let (cs, ce) = (self.runs[c].start, self.runs[c].end);
            // Skip runs of the row above that end before this one starts (diagonal touch
            // counts, so `end == start` still connects).
            while p < cur && self.runs[p].end < cs {
                p += 1;
            }
            let mut q = p;
            while q < cur && self.runs[q].start <= ce {
                if self.runs[q].class == self.runs[c].class {
                    self.union(q, c);
                }
                q += 1;
            }
        }
    }

    fn find(&mut self, mut i: usize) -> usize {
        while self.runs[i].parent as usize != i {
            let gp = self.runs[self.runs[i].parent as usize].parent;
            self.runs[i].parent = gp;
            i = gp as usize;
        }
        i
    }

    fn union(&mut self, a: usize, b: usize) {
        let ra = self.find(a);
        let rb = self.find(b);
        if ra != rb {
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.runs[hi].parent = lo as u32;
        }
    }

    fn collect_blobs(&mut self) {
        for i in 0..self.run_count {
            let root = self.find(i);
            let blob = if root == i {
                if self.blob_count >= MAX_BLOBS {
                    self.dropped_blobs += 1;
                    u32::MAX
                } else {
                    let r = self.runs[i];
                    self.blobs[self.blob_count] = Blob {
                        class: r.class,
                        count: 0,
                        c0: r.start,
                        c1: r.end - 1,
                        r0: r.row,
                        r1: r.row,
                        first_run: u32::MAX,
                    };
                    self.blob_count += 1;
                    (self.blob_count - 1) as u32
                }
            } else {
                // Roots always come first (the parent is the smallest index).
                self.runs[root].blob
            };
            self.runs[i].blob = blob;
            if blob == u32::MAX {
                continue;
            }
            let r = self.runs[i];
            let b = &mut self.blobs[blob as usize];
            b.count += (r.end - r.start) as u32;
            b.c0 = b.c0.min(r.start);
            b.c1 = b.c1.max(r.end - 1);
            b.r0 = b.r0.min(r.row);
            b.r1 = b.r1.max(r.row);
            self.runs[i].next = b.first_run;
            b.first_run = i as u32;
        }
    }

    /// Writes blob `b`'s label into the label image (`on`) or clears it.
    pub fn label(&mut self, b: usize, on: bool) {
        let value = if on {
            (b + 1).min(u16::MAX as usize) as u16
        } else {
            0
        };
        let mut r = self.blobs[b].first_run;
        while r != u32::MAX {
            let run = self.runs[r as usize];
            let base = run.row as usize * self.width;
            self.labels[base + run.start as usize..base + run.end as usize].fill(value);
            r = run.next;
        }
    }

    /// Sub-pixel centroid of blob `b` (which must be labelled, see [`Segmenter::label`]),
    /// weighting each pixel by the coverage it implies. Chromatic blobs: the blob's pixels
    /// and the unlabelled pixels 4-adjacent to them, weighted by chroma above the noise
    /// floor (a marking mixed with a neutral keeps its hue, its chroma scales with
    /// coverage). White blobs: every pixel of the bounding box grown by two that no other
    /// blob owns, weighted by brightness above the local background (the mean of the box's
    /// outer frame). `None` when the weights sum to nothing.
    pub fn refine(&self, b: usize, pixels: &[u8], stride: usize) -> Option<Centroid> {
        let blob = self.blobs[b];
        let me = (b + 1).min(u16::MAX as usize) as u16;
        let white = blob.colour() == ColourClass::White;
        let grow = if white { 2 } else { 1 };
        let c0 = (blob.c0 as usize).saturating_sub(grow);
        let r0 = (blob.r0 as usize).saturating_sub(grow);
        let c1 = (blob.c1 as usize + grow).min(self.width - 1);
        let r1 = (blob.r1 as usize + grow).min(self.height - 1);
        let px = |col: usize, row: usize| {
            let i = row * stride + col * 3;
            (pixels[i] as f32, pixels[i + 1] as f32, pixels[i + 2] as f32)
        };
        let background = if white {
            // Frame one pixel outside the window.
            let (fc0, fr0) = (c0.saturating_sub(1), r0.saturating_sub(1));
            let (fc1, fr1) = ((c1 + 1).min(self.width - 1), (r1 + 1).min(self.height - 1));
            let (mut sum, mut n) = (0.0f32, 0u32);
            for row in fr0..=fr1 {
                for col in fc0..=fc1 {
                    let edge = row == fr0 || row == fr1 || col == fc0 || col == fc1;
                    if edge && self.labels[row * self.width + col] == 0 {
                        let (r, g, bl) = px(col, row);
                        sum += (r + g + bl) / 3.0;
                        n += 1;
                    }
                }
            }
            if n == 0 {
                return None;
            }
            sum / n as f32
        } else {
            0.0
        };
        let (mut sw, mut su, mut sv) = (0.0f64, 0.0f64, 0.0f64);
        for row in r0..=r1 {
            for col in c0..=c1 {
                let l = self.labels[row * self.width + col];
                let take = if white {
                    l == 0 || l == me
                } else if l == me {
                    true
                } else if l == 0 {
                    self.touches(col, row, me)
                } else {
                    false
                };
                if !take {
                    continue;
                }
                let (r, g, bl) = px(col, row);
                let w = if white {
                    (r + g + bl) / 3.0 - background
                } else {
                    (r.max(g).max(bl) - r.min(g).min(bl) - CHROMA_NOISE_FLOOR).max(0.0)
                };
                sw += w as f64;
                su += w as f64 * (col as f64 + 0.5);
                sv += w as f64 * (row as f64 + 0.5);
            }
        }
        if sw <= 1e-3 {
            return None;
        }
        Some(Centroid {
            u: (su / sw) as f32,
            v: (sv / sw) as f32,
            mass: sw as f32,
        })
    }

    fn touches(&self, col: usize, row: usize, me: u16) -> bool {
        let w = self.width;
        let i = row * w + col;
        (col > 0 && self.labels[i - 1] == me)
            || (col + 1 < w && self.labels[i + 1] == me)
            || (row > 0 && self.labels[i - w] == me)
            || (row + 1 < self.height && self.labels[i + w] == me)
    }
}

/// The lookup table's index of a colour.
#[inline]
fn lut_index(r: u8, g: u8, b: u8) -> usize {
    ((r as usize >> LUT_SHIFT) << (2 * LUT_BITS))
        | ((g as usize >> LUT_SHIFT) << LUT_BITS)
        | (b as usize >> LUT_SHIFT)
}

/// Asks the cache for every line `bytes` touches, without waiting; a hint only.
fn prefetch(bytes: &[u8]) {
    #[cfg(target_arch = "x86_64")]
    {
        // One address per 64 bytes from the first, and the last byte: every line touched,
        // wherever the slice starts.
        let last = bytes.len().checked_sub(1);
        for i in (0..bytes.len()).step_by(64).chain(last) {
            // SAFETY: a prefetch never faults and changes no memory; `i` is in bounds.
            unsafe {
                std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                    bytes.as_ptr().add(i) as *const i8,
                )
            };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = bytes;
}

/// One table look-up per pixel of `rgb` into `out`, without a branch; the index is below
/// `LUT_LEN` by construction, so the look-up needs no bounds check.
fn classify_span(lut: &[u8; LUT_LEN], rgb: &[u8], out: &mut [u8]) {
    for (o, px) in out.iter_mut().zip(rgb.chunks_exact(3)) {
        *o = lut[lut_index(px[0], px[1], px[2])];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_colours_classify_under_the_lighting_range() {
        for gain in [0.7f32, 1.0, 1.3] {
            let check = |c: Rgb, want: ColourClass| {
                let s = |v: u8| (v as f32 * gain).min(255.0);
                assert_eq!(classify(s(c[0]), s(c[1]), s(c[2])), want, "{c:?} at {gain}");
            };
            check(BALL_RGB, ColourClass::Ball);
            check(OUR_TEAM_RGB, ColourClass::OurTeam);
            check(THEIR_TEAM_RGB, ColourClass::TheirTeam);
            for (i, c) in ID_PATCH_RGB.iter().enumerate() {
                check(*c, ColourClass::from_u8(ColourClass::Id0 as u8 + i as u8));
            }
            check(LINE_RGB, ColourClass::White);
            check(shared_types::FLOOR_RGB, ColourClass::None);
            check(shared_types::SURROUND_RGB, ColourClass::None);
            check(shared_types::ROBOT_TOP_RGB, ColourClass::None);
        }
    }

    #[test]
    fn finds_blobs_and_centroids() {
        let (w, h) = (40usize, 30usize);
        let mut img = vec![38u8; w * h * 3];
        // A 5x4 orange rectangle at columns 10..15, rows 8..12, and a diagonal pair of
        // blue pixels (8-connected).
        for row in 8..12 {
            for col in 10..15 {
                img[(row * w + col) * 3..][..3].copy_from_slice(&BALL_RGB);
            }
        }
        img[(20 * w + 30) * 3..][..3].copy_from_slice(&OUR_TEAM_RGB);
        img[(21 * w + 31) * 3..][..3].copy_from_slice(&OUR_TEAM_RGB);
        let mut s = Segmenter::new(w, h);
        s.segment(&img, w * 3).unwrap();
        assert_eq!(s.blobs().len(), 2);
        let ball = s
            .blobs()
            .iter()
            .position(|b| b.colour() == ColourClass::Ball)
            .unwrap();
        assert_eq!(s.blobs()[ball].count, 20);
        s.label(ball, true);
        let c = s.refine(ball, &img, w * 3).unwrap();
        assert!(
            (c.u - 12.5).abs() < 1e-4 && (c.v - 10.0).abs() < 1e-4,
            "{c:?}"
        );
        s.label(ball, false);
        let blue = s
            .blobs()
            .iter()
            .find(|b| b.colour() == ColourClass::OurTeam)
            .unwrap();
        assert_eq!(blue.count, 2);
    }
}
