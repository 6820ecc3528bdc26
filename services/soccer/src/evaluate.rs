//! Vision against ground truth, matched by frame number. Runs in the launcher, outside the
//! control path.

use hdrhistogram::Histogram;
use shared_types::{Detections, GroundTruth, MAX_TEAM_SIZE};

const RING: usize = 256;

/// Error percentiles of vision.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VisionError {
    /// Ball position error p99.
    pub ball_mm_p99: f64,
    /// Robot position error p99 (both teams).
    pub robot_mm_p99: f64,
    /// Robot heading error p99.
    pub heading_deg_p99: f64,
    /// Ball position error p50.
    pub ball_mm_p50: f64,
    /// Robot position error p50.
    pub robot_mm_p50: f64,
    /// Heading error p50.
    pub heading_deg_p50: f64,
    /// Detection messages matched with a truth.
    pub frames_matched: u64,
    /// Robots in the truth that the matched detection did not report as measured.
    pub robots_missed: u64,
    /// Robot samples in the error histograms.
    pub robot_samples: u64,
    /// Ball samples.
    pub ball_samples: u64,
}

/// Matches detections to ground truth by frame number and accumulates errors.
pub struct Evaluator {
    truths: Box<[GroundTruth; RING]>,
    ball_um: Histogram<u64>,
    robot_um: Histogram<u64>,
    heading_mdeg: Histogram<u64>,
    frames_matched: u64,
    robots_missed: u64,
}

impl Default for Evaluator {
    fn default() -> Self {
        Self::new()
    }
}

fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 100_000_000, 3).expect("static bounds")
}

/// The size of angle `a` (radians), wrapped, in degrees.
fn wrap_deg(a: f32) -> f32 {
    shared_types::wrap_angle_f32(a).abs().to_degrees()
}

impl Evaluator {
    /// An empty evaluator.
    pub fn new() -> Evaluator {
        Evaluator {
            truths: Box::new([GroundTruth::default(); RING]),
            ball_um: hist(),
            robot_um: hist(),
            heading_mdeg: hist(),
            frames_matched: 0,
            robots_missed: 0,
        }
    }

    /// Stores a truth.
    pub fn add_truth(&mut self, t: GroundTruth) {
        self.truths[t.frame_no as usize % RING] = t;
    }

    fn record(h: &mut Histogram<u64>, v: f32) {
        let v = if v.is_finite() { v } else { 1e5 };
        let _ = h.record(((v * 1000.0) as u64).clamp(1, 100_000_000));
    }

    /// Matches a detection with its truth, if still held.
    pub fn add_detection(&mut self, d: &Detections) {
        if d.calibrated == 0 {
            return;
        }
        let t = self.truths[d.stamp.frame_no as usize % RING];
        if t.frame_no != d.stamp.frame_no || t.frame_no == 0 {
            return;
        }
        self.frames_matched += 1;
        if d.ball.valid == 1 && d.ball.frames_unseen == 0 {
            let e = (d.ball.x_mm - t.ball.x_mm).hypot(d.ball.y_mm - t.ball.y_mm);
            Self::record(&mut self.ball_um, e);
        }
        let n = (t.team_size as usize).min(MAX_TEAM_SIZE);
        for id in 0..n {
            let (dr, tr) = (d.ours[id], t.ours[id]);
            if dr.valid == 1 && dr.frames_unseen == 0 {
                let e = (dr.x_mm - tr.x_mm).hypot(dr.y_mm - tr.y_mm);
                Self::record(&mut self.robot_um, e);
                Self::record(
                    &mut self.heading_mdeg,
                    wrap_deg(dr.heading_rad - tr.heading_rad),
                );
            } else {
                self.robots_missed += 1;
            }
        }
        // Opponents: each truth robot against the nearest measured detection.
        for tr in t.theirs.iter().take(n) {
            let best = d
                .theirs
                .iter()
                .filter(|r| r.valid == 1 && r.frames_unseen == 0)
                .map(|r| ((r.x_mm - tr.x_mm).hypot(r.y_mm - tr.y_mm), r))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match best {
                Some((e, r)) if e < 100.0 => {
                    Self::record(&mut self.robot_um, e);
                    Self::record(
                        &mut self.heading_mdeg,
                        wrap_deg(r.heading_rad - tr.heading_rad),
                    );
                }
                _ => self.robots_missed += 1,
            }
        }
    }

    /// The percentiles so far.
    pub fn result(&self) -> VisionError {
        let q = |h: &Histogram<u64>, p: f64| {
            if h.is_empty() {
                0.0
            } else {
                h.value_at_quantile(p) as f64 / 1000.0
            }
        };
        VisionError {
            ball_mm_p99: q(&self.ball_um, 0.99),
            robot_mm_p99: q(&self.robot_um, 0.99),
            heading_deg_p99: q(&self.heading_mdeg, 0.99),
            ball_mm_p50: q(&self.ball_um, 0.5),
            robot_mm_p50: q(&self.robot_um, 0.5),
            heading_deg_p50: q(&self.heading_mdeg, 0.5),
            frames_matched: self.frames_matched,
            robots_missed: self.robots_missed,
            robot_samples: self.robot_um.len(),
            ball_samples: self.ball_um.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_by_frame_and_measures_error() {
        let mut e = Evaluator::new();
        let mut t = GroundTruth {
            frame_no: 7,
            team_size: 1,
            ..Default::default()
        };
        t.ours[0].x_mm = 100.0;
        t.ours[0].heading_rad = 0.1;
        t.theirs[0].x_mm = -100.0;
        e.add_truth(t);
        let mut d = Detections {
            calibrated: 1,
            ..Default::default()
        };
        d.stamp.frame_no = 7;
        d.ball.valid = 1;
        d.ball.x_mm = 3.0;
        d.ours[0].valid = 1;
        d.ours[0].x_mm = 104.0;
        d.ours[0].heading_rad = 0.1 + 2f32.to_radians();
        d.theirs[3].valid = 1;
        d.theirs[3].x_mm = -101.0;
        e.add_detection(&d);
        d.stamp.frame_no = 8; // no truth for it: ignored
        e.add_detection(&d);
        let r = e.result();
        assert_eq!(r.frames_matched, 1);
        assert!((r.ball_mm_p99 - 3.0).abs() < 0.01);
        assert!((r.robot_mm_p99 - 4.0).abs() < 0.01);
        assert!((r.heading_deg_p99 - 2.0).abs() < 0.01);
        assert_eq!(r.robots_missed, 0);
    }
}
