//! The command line's harness: each module runs one command (or the commands of one concern)
//! through the built binary (`runner`, the one way to run it) and checks what a user sees:
//! output, files, exit codes, errors naming the flag. What the commands compute is tested in the
//! harness of the crate that computes it (`crates/*/tests/*/main.rs`).

mod runner;

mod commands;
mod estimate;
mod eval;
mod hardening;
mod photo;
mod photo_inputs;
mod photo_pose;
mod photo_response;
mod photo_speed;
mod stability;
mod study;
mod sun;
mod sun_search;
