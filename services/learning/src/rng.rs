//! The crate's only source of randomness: the workspace's xoshiro256** seeded through
//! SplitMix64, [`prng::Xoshiro256StarStar`].
//!
//! Everything is integer arithmetic on `u64` (and one exact conversion to `f64`), so a seed
//! gives the same stream on every platform, 32- or 64-bit, in debug or release. It is not
//! cryptographic. Every learner and game takes `&mut Rng` explicitly; nothing in the crate
//! draws from a hidden or global generator.

pub use prng::Xoshiro256StarStar as Rng;
