//! A small stochastic Markov game shared by the integration tests.

#![allow(dead_code)]

use learning::{MarkovGame, Rng, Step};

/// A corridor of `LEN` cells. The first player moves left, stays or moves right; so does
/// the opponent, pushing the same token. With probability 0.1 the token slips one extra
/// cell at random. Reaching the right end pays +1, the left end -1; both end the episode.
/// Episodes start in one of the two middle cells.
#[derive(Debug, Clone, Default)]
pub struct Corridor;

pub const LEN: usize = 8;

impl MarkovGame for Corridor {
    fn n_states(&self) -> usize {
        LEN
    }

    fn n_actions(&self) -> usize {
        3
    }

    fn n_opponent_actions(&self) -> usize {
        3
    }

    fn reset(&mut self, rng: &mut Rng) -> usize {
        LEN / 2 - 1 + rng.below(2)
    }

    fn step(&mut self, state: usize, a: usize, o: usize, rng: &mut Rng) -> Step {
        let mut pos = state as i64 + (a as i64 - 1) + (o as i64 - 1);
        if rng.chance(0.1) {
            pos += if rng.chance(0.5) { 1 } else { -1 };
        }
        let pos = pos.clamp(0, LEN as i64 - 1) as usize;
        let (reward, terminal) = match pos {
            0 => (-1.0, true),
            p if p == LEN - 1 => (1.0, true),
            _ => (0.0, false),
        };
        Step {
            reward,
            next_state: pos,
            terminal,
        }
    }
}

/// Bit patterns of a weight table, for exact comparison.
pub fn bits(weights: &[f64]) -> Vec<u64> {
    weights.iter().map(|w| w.to_bits()).collect()
}
