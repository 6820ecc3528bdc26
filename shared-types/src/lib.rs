//! `shared-types` owns every payload that crosses a process boundary, the service names,
//! the field geometry, the clock, and the exit reports every process writes for the launcher
//! ([`reports`]). It holds no logic beyond constructors and small
//! conversions.
//!
//! Conventions, for every payload:
//! * `#[repr(C)]`, fixed size, no implicit padding (explicit `_reserved` fields instead), so
//!   a program in another language can read the bytes. Sizes are checked at compile time.
//! * All integers and floats are little-endian (the host order of every supported target).
//! * Lengths are millimetres (`_mm`), speeds millimetres per second (`_mm_s`), angles
//!   radians (`_rad`), times `CLOCK_MONOTONIC` nanoseconds (`_ns`).
//! * Field frame: origin at the centre spot, +x towards the goal our team attacks, +y to the
//!   left when looking along +x, heading counter-clockwise from +x.

pub mod geometry;
pub mod hops;
pub mod markings;
pub mod payloads;
pub mod reports;
pub mod services;
pub mod time;

pub use geometry::*;
pub use markings::*;
pub use payloads::*;
