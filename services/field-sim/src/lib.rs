//! The world: physics, referee, opponents, camera, our robots' firmware, the faults
//! injected into them, and the process that runs it all.
pub mod camera;
pub mod faults;
pub mod firmware;
pub mod opponents;
pub mod physics;
pub mod referee;
pub mod rng;
pub mod safety;
pub mod service;
pub mod world;
