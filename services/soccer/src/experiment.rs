//! `soccer experiment` (in progress).
