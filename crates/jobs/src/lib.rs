//! sunsky's long jobs, each a study or a measurement over many renders:
//! - [`eval`]: the thesis's evaluation protocols (and the path-traced second reference), report and charts;
//! - [`study`]: how many hemisphere lights a scene needs (speed against accuracy, auto pick, shards);
//! - [`stability`]: degradation sweeps, breakdown points, confidence calibration;
//! - [`bench`]: the real-time loop's budgets (capture on/off, N = 256 against N = 1, memory, waits);
//! - [`imperfect`]: photo mode on tone-mapped path-traced photos of the claim scenes, without and with calibration;
//! - [`interreflect`]: photo mode on path-traced photos of scenes with strong interreflection (issue 35);
//! - [`photo_bench`]: photo mode's phases, cold and warm, against the earlier path.

pub mod bench;
pub mod eval;
pub mod imperfect;
pub mod interreflect;
pub mod photo_bench;
pub mod stability;
pub mod study;
