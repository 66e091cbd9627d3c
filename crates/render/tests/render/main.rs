//! The render crate's harness, one module per concern, each with the Khronos validation layer
//! on (`sunsky_testkit::core`) and failing on any message:
//! - `radiometry`: closed forms of `c`, `s` and radiance; `sky_visibility`: convergence, the
//!   shadow paths, the three-channel pass; `pool`: memory that does not grow, budgets;
//! - `estimator`: the estimator on rendered captures (the protocols, degenerate cases);
//! - `composite`: the GPU composite against the CPU's (bounce light and the shaped sky too);
//! - `insert`, `photo` (with the path tracer's references), `frame_loop`, `loop_bounce`,
//!   `bounce_probe`; `bake`: the twin-bake cache and the gather of every order at once;
//! - `sun_rays`: photo mode's sun visibility by shadow rays against an exact shadow (the
//!   digital view's and the bounce maps' surfels').

mod bake;
mod bounce_probe;
mod calibrate;
mod composite;
mod estimator;
mod frame_loop;
mod insert;
mod loop_bounce;
mod materials;
mod photo;
mod pool;
mod pose;
mod radiometry;
mod response;
mod sky_candidates;
mod sky_visibility;
mod sun_rays;
