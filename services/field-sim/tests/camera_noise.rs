//! The camera's noise is what its config says, whatever makes it cheap: per pixel and
//! channel, σ = `noise_sigma`, uncorrelated between consecutive frames, and with no fixed
//! pattern. Measured on the rendered frames against the same camera without noise, so the
//! noise is exactly `frame - clean` wherever neither saturates.
//!
//! Broken on purpose once each (issue 14), and seen to fail (σ = 4):
//! * the same row offsets in every frame (drawn from `Rng::new(7)` in each `Noise::add`):
//!   frame-to-frame correlation 1.000, pattern ratio 64.0;
//! * two fixed sets of row offsets, alternating frame by frame: correlation 0.000, but
//!   pattern ratio 32.0;
//! * the table made with σ/2: σ measured 2.02.

use field_sim::camera::{Camera, CameraConfig};
use shared_types::GroundTruth;

/// Frames averaged for the fixed-pattern statistic (and paired for the correlation).
const FRAMES: usize = 64;

/// What the noise of `FRAMES` frames measured.
struct NoiseStats {
    /// Samples (pixel channels) per frame in the region.
    samples: usize,
    /// Standard deviation of `frame - clean` over the region and all frames.
    sigma: f64,
    /// Correlation of the noise at the same pixel channel in consecutive frames, pooled over
    /// all consecutive pairs.
    frame_correlation: f64,
    /// Variance across pixel channels of their mean noise over the frames, over what
    /// independent frames predict (σ² / FRAMES): 1 without a fixed pattern, `FRAMES` for a
    /// pattern that never changes.
    pattern_ratio: f64,
}

/// No ball, no robots: the field only.
fn empty() -> GroundTruth {
    let mut truth = GroundTruth::default();
    truth.ball.x_mm = f32::NAN;
    truth
}

fn measure(config: CameraConfig) -> NoiseStats {
    let sigma = config.noise_sigma as f64;
    let mut noisy = Camera::new(config).unwrap();
    let mut quiet = Camera::new(CameraConfig {
        noise_sigma: 0.0,
        ..config
    })
    .unwrap();
    let truth = empty();
    let mut clean = vec![0u8; quiet.frame_bytes()];
    quiet.render(&truth, &mut clean).unwrap();
    // The region: every pixel channel at least 5 σ from either end of the byte, so that no
    // noise sample saturates. At σ = 4 that is the floor, the surroundings and the lines on
    // the darker side of the lighting gradient.
    let margin = 5.0 * sigma + 1.0;
    let region: Vec<usize> = (0..clean.len())
        .filter(|&i| (clean[i] as f64) >= margin && (clean[i] as f64) <= 255.0 - margin)
        .collect();
    assert!(region.len() > 300_000, "region of {} samples", region.len());

    let mut frame = vec![0u8; noisy.frame_bytes()];
    let mut previous = vec![0i16; region.len()];
    let mut sum = vec![0i32; region.len()];
    let (mut s1, mut s2, mut cross, mut prev2, mut this2) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
    for f in 0..FRAMES {
        noisy.render(&truth, &mut frame).unwrap();
        for (k, &i) in region.iter().enumerate() {
            let n = frame[i] as i16 - clean[i] as i16;
            let (nf, pf) = (n as f64, previous[k] as f64);
            s1 += nf;
            s2 += nf * nf;
            if f > 0 {
                cross += nf * pf;
                prev2 += pf * pf;
                this2 += nf * nf;
            }
            sum[k] += n as i32;
            previous[k] = n;
        }
    }
    let count = (region.len() * FRAMES) as f64;
    let mean = s1 / count;
    let var = s2 / count - mean * mean;
    let means = sum.iter().map(|&s| s as f64 / FRAMES as f64);
    let m1: f64 = means.clone().sum::<f64>() / region.len() as f64;
    let mvar = means.map(|m| (m - m1).powi(2)).sum::<f64>() / (region.len() - 1) as f64;
    NoiseStats {
        samples: region.len(),
        sigma: var.sqrt(),
        frame_correlation: cross / (prev2 * this2).sqrt(),
        pattern_ratio: mvar * FRAMES as f64 / var,
    }
}

#[test]
fn noise_has_the_configured_sigma_is_fresh_each_frame_and_has_no_fixed_pattern() {
    for (sigma, seed) in [(4.0f32, 1u64), (6.0, 77)] {
        let stats = measure(CameraConfig {
            noise_sigma: sigma,
            seed,
            ..CameraConfig::default()
        });
        println!(
            "σ = {sigma}: measured σ {:.3}, frame-to-frame correlation {:+.5}, pattern ratio \
             {:.3} ({} samples a frame, {FRAMES} frames)",
            stats.sigma, stats.frame_correlation, stats.pattern_ratio, stats.samples
        );
        // Rounding to whole levels adds 1/12 to the variance: 4.010 for 4. The table's own
        // spread is a few tenths of a per cent.
        let want = ((sigma as f64).powi(2) + 1.0 / 12.0).sqrt();
        assert!(
            (stats.sigma - want).abs() < 0.03 * want,
            "σ {:.3}, config {sigma} (expected {want:.3} with rounding)",
            stats.sigma
        );
        // Independent frames: 0 within a few 1/√(samples · frames) ≈ 0.0002.
        assert!(
            stats.frame_correlation.abs() < 0.01,
            "consecutive frames correlate: {:.4}",
            stats.frame_correlation
        );
        // No fixed pattern: the per-pixel means spread as σ/√FRAMES (ratio 1 within a few
        // per cent at these sample counts); a pattern that never changes gives FRAMES.
        assert!(
            (0.9..1.1).contains(&stats.pattern_ratio),
            "per-pixel means spread {:.3} × what fresh noise predicts",
            stats.pattern_ratio
        );
    }
}
