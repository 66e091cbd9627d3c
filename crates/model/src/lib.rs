//! sunsky's model layer: everything about light that needs no GPU and no file. A newcomer
//! starts with [`model`] (the lighting model, written once for the CPU; `shaders/model.glsl`
//! is its GPU twin) and [`light`] (the light it is lit with).
//!
//! Brief overview, one concern a module:
//! - [`model`]: `L = rho/pi (La (c + b_sky) + Ld (s max(0, n.l) + b_sun))`, its columns, the
//!   per-channel terms (bounce light, a shaped sky's channels, a footprint's share) and the
//!   composite rule;
//! - [`light`]: the light (La, Ld), the one type every layer uses;
//! - [`hemisphere`]: the hemisphere lights' directions, weights and shadow projection;
//! - [`sky`]: the sky's shape (uniform, Hosek-Wilkie) as weights of those lights;
//! - [`sun`]: the sun's position from time and place (NREL SPA), in the twin's frame;
//! - [`colour`]: sRGB and exposure, for the I/O edges;
//! - [`response`]: the camera's inverse response fitted from a photo with its light;
//! - [`materials`]: the materials' colour gains fitted from a photo with its light;
//! - [`pose`]: the camera's pose fitted from a photo by direct photometric alignment;
//! - [`ray_cast`]: the sun visibility by shadow rays against the twin's triangles (a BVH);
//! - [`calibration`]: which of those a photo needs, by held-out residual over image tiles;
//! - [`estimator`]: La and Ld by least squares (plain and robust) on slices or packed captures;
//! - [`temporal`]: the temporal filter of an estimate stream;
//! - [`engine_light`]: the estimate as AR engines take light (a directional light, sky SH).
//!
//! This crate depends on no Vulkan loader, shader compiler or command-line parser: it builds
//! and tests on a machine without a GPU or its drivers (`cargo test -p sunsky-model`).

pub mod calibration;
pub mod colour;
pub mod engine_light;
pub mod estimator;
pub mod hemisphere;
pub mod light;
pub mod materials;
pub mod model;
pub mod pose;
pub mod ray_cast;
pub mod response;
mod rng;
pub mod sky;
pub mod sun;
pub mod temporal;

pub use light::{Light, Lighting};
