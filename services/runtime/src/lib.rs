//! `runtime` owns what every service process shares: the iceoryx2 node and typed ports
//! ([`ipc`]), the loop drivers ([`looping`]), real-time setup ([`rt`]), the strict config
//! ([`config`]), the one way to write a stage ([`stage`]), the counting allocator ([`alloc`]), shutdown signals ([`signals`]), the
//! common command line of a service ([`args`]), the per-process exit report ([`report`]) and
//! owner-only files and the check of the stack's own folders ([`security`]), the one logger
//! ([`logger`]), what belongs to
//! a stack prefix machine-wide: its lock and emergency-stop latch ([`prefix`]), and each
//! loop's liveness reports ([`progress`]).
//!
//! It must never contain soccer logic: it moves bytes and keeps time.

pub mod alloc;
pub mod args;
pub mod config;
pub mod ipc;
pub mod latency;
pub mod logger;
pub mod looping;
pub mod prefix;
pub mod progress;
pub mod report;
pub mod rt;
pub mod security;
pub mod service;
pub mod signals;
pub mod stack_service;
pub mod stage;
