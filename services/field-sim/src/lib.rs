//! placeholder
pub mod camera;
pub mod firmware;
pub mod opponents;
pub mod physics;
pub mod referee;
pub mod rng;
pub mod service;
pub mod world;
