//! `telemark` as a library: what the command-line tool reads and writes, kept apart from
//! `main.rs` so that every file contract can be tested without running the binary.

pub mod commands;
pub mod formats;
pub mod html;
pub mod jumps;
pub mod report;
pub mod synthetic;
