//! The headless trainer: field-sim's [`field_sim::world::World`] and the strategy library in
//! one process, no clock, no IPC ([`headless`]); the training of the formation learners
//! against a built-in opponent ([`train`], `soccer train`); the paper's experiments over
//! several seeds ([`experiment`], `soccer experiment`); the statistics of their reports ([`stats`]); Ctrl-C ([`interrupt`]); their charts are
//! [`charts::line`].
//!
//! Its binary, `soccer-trainer`, is what `soccer train` and `soccer experiment` run (the
//! launcher passes every argument through), so the launcher never links the simulator.

pub mod choices;
pub mod experiment;
pub mod headless;
pub mod interrupt;
pub mod pool;
pub mod stats;
pub mod train;
