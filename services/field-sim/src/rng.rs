//! The simulator's one source of noise (placement jitter, wheel-gain spread, camera noise):
//! the workspace's SplitMix64, [`prng::SplitMix64`], seeded per consumer and split with
//! [`Rng::fork`], so adding draws in one consumer does not shift the numbers another sees.

pub use prng::SplitMix64 as Rng;
