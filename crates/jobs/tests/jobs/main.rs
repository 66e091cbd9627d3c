//! The jobs crate's harness: the evaluation (the embedded protocols against the shared
//! reference), the light-count study's auto pick, stability sweeps and the temporal filter on
//! the loop. Their commands' output is the command line harness's.

mod eval;
mod stability;
mod study;
