//! The sensor noise: Gaussian per pixel and channel, fresh in every frame, at the cost of a
//! table read.
//!
//! A table of `TABLE_LEN` rounded Gaussian samples (σ = `noise_sigma`) is made once. Each
//! frame, every row of the image reads its `width * 3` samples from its own random offset
//! into the table, drawn anew per row and frame. So a pixel's noise is one table sample
//! picked at random in each frame: the same σ, independent of the previous frame's (the
//! chance that a row gets the same offset twice is `1 / TABLE_LEN`), and with no fixed
//! pattern (its mean over `n` frames spreads as σ/√n). The table is small enough to stay in
//! the L1 cache while a row is written, so the noise pass costs about one read of the
//! background and one write of the frame (`tests/camera_noise.rs` measures all three
//! properties).

use crate::rng::Rng;

/// Samples in the table (a power of two, so an offset is a mask of a random number).
const TABLE_LEN: usize = 1 << 14;

/// Bytes added at a time: long enough to vectorise, and every row holds whole chunks of it
/// or a short tail.
const CHUNK: usize = 64;

/// The noise of the current frame.
pub(super) struct Noise {
    /// `TABLE_LEN + row_bytes` samples, so that a row read from any offset stays inside.
    table: Vec<i8>,
    /// Table offset of each row in the current frame.
    row_offset: Vec<u32>,
    row_bytes: usize,
    rng: Rng,
}

impl Noise {
    /// The table for rows of `row_bytes` bytes, `rows` of them; `table_seed` makes the table
    /// and `rng` draws the offsets.
    pub fn new(sigma: f32, table_seed: u64, rng: Rng, row_bytes: usize, rows: usize) -> Noise {
        let mut table_rng = Rng::new(table_seed);
        let draws: Vec<f64> = (0..TABLE_LEN + row_bytes)
            .map(|_| f64::from(table_rng.normal_f32()))
            .collect();
        // Standardised, so that a table this small still has σ exactly (before rounding).
        let n = draws.len() as f64;
        let mean = draws.iter().sum::<f64>() / n;
        let sd = (draws.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n).sqrt();
        let table = draws
            .iter()
            .map(|d| {
                ((d - mean) / sd * f64::from(sigma))
                    .round()
                    .clamp(-127.0, 127.0) as i8
            })
            .collect();
        Noise {
            table,
            row_offset: vec![0; rows],
            row_bytes,
            rng,
        }
    }

    /// Draws the current frame's noise and writes `background` plus that noise, saturated
    /// to 0–255, into `out` (both at least `rows * row_bytes` long).
    pub fn add(&mut self, background: &[u8], out: &mut [u8]) {
        let rows = background
            .chunks_exact(self.row_bytes)
            .zip(out.chunks_exact_mut(self.row_bytes));
        for ((src, dst), offset) in rows.zip(self.row_offset.iter_mut()) {
            *offset = (self.rng.next_u64() & (TABLE_LEN as u64 - 1)) as u32;
            let start = *offset as usize;
            let noise = &self.table[start..start + self.row_bytes];
            add_row(dst, src, noise);
        }
    }

    /// The current frame's noise of row `row` (`row_bytes` samples; empty past the last
    /// row).
    pub fn row(&self, row: usize) -> &[i8] {
        match self.row_offset.get(row) {
            Some(&o) => &self.table[o as usize..o as usize + self.row_bytes],
            None => &[],
        }
    }
}

/// `dst = src + noise`, saturated to 0–255, in chunks the compiler vectorises (a byte with
/// its top bit flipped is the same value less 128 as an `i8`, so the saturating unsigned +
/// signed add is one signed saturating add between two flips).
fn add_row(dst: &mut [u8], src: &[u8], noise: &[i8]) {
    let mut d = dst.chunks_exact_mut(CHUNK);
    let mut s = src.chunks_exact(CHUNK);
    let mut n = noise.chunks_exact(CHUNK);
    for ((d, s), n) in (&mut d).zip(&mut s).zip(&mut n) {
        add_bytes(d, s, n);
    }
    add_bytes(d.into_remainder(), s.remainder(), n.remainder());
}

#[inline(always)]
fn add_bytes(dst: &mut [u8], src: &[u8], noise: &[i8]) {
    for ((d, &s), &n) in dst.iter_mut().zip(src).zip(noise) {
        *d = ((s ^ 0x80) as i8).saturating_add(n) as u8 ^ 0x80;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturating_add_matches_the_clamped_sum() {
        let src: Vec<u8> = (0..=255u8).cycle().take(3 * 256 + 7).collect();
        let noise: Vec<i8> = (0..src.len())
            .map(|i| ((i * 37) % 256) as u8 as i8)
            .collect();
        let mut dst = vec![0u8; src.len()];
        add_row(&mut dst, &src, &noise);
        for i in 0..src.len() {
            let want = (src[i] as i16 + noise[i] as i16).clamp(0, 255) as u8;
            assert_eq!(dst[i], want, "{} + {}", src[i], noise[i]);
        }
    }
}
