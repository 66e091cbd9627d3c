//! sunsky: estimate the light of an outdoor scene (sky La, sun Ld) from a digital view and a
//! camera view, rendered headless with Vulkan (Mesa lavapipe is the reference device).
//!
//! Start with `docs/architecture.md`. Modules, one concern each:
//! - [`vk`]: Vulkan core (instance, validation counters, device, queue, allocator)
//! - [`pool`]: the one image pool (every target, array and staging buffer)
//! - [`readback`]: the timeline-semaphore submission ring and image readback
//! - [`passes`]: digital view G-buffer, shadow maps, fullscreen passes (s, c, camera view)
//! - [`scene`]: TOML scenes, OBJ/MTL, procedural assets; [`gpu_scene`]: its GPU copy
//! - [`hemisphere`]: hemisphere-light directions and weights
//! - [`renderer`]: one frame of the digital and camera views
//! - [`capture`]: `sunsky-capture/1` folders
//! - [`estimator`]: La/Ld least squares (plain and robust), on slices; [`estimate_io`]: its inputs from disk
//! - [`engine_light`]: the estimate as AR engines take light (directional light + sky SH)
//! - [`frame_loop`]: the real-time loop (frames in flight, async capture, estimation worker); [`bench`]: its budgets
//! - [`protocol`]: the thesis's light-over-time protocols (day cycle, light steps)
//! - [`eval`]: the thesis's evaluation protocols, report and charts
//! - [`study`]: the hemisphere light-count study (speed against accuracy, auto pick, shards)
//! - [`sky`]: the sky's shape (uniform, Hosek-Wilkie) as weights of the hemisphere lights
//! - [`sun`]: the sun's position from time and place (NREL SPA) in the twin's frame
//! - [`sun_search`]: the sun direction from a photo's shadows (`estimate --photo --sun-search`)
//! - [`stability`]: degradation sweeps, breakdown points, confidence calibration
//! - [`temporal`]: temporal filter of an estimate stream (Kalman, confidence-weighted, step gate)
//! - [`output`]: atomic file writes and output names kept inside `--out`
//! - [`cli`]: the `sunsky` command line; [`capi`]: the C ABI (include/sunsky.h)

pub mod bench;
pub mod capi;
pub mod capture;
pub mod cli;
pub mod colour;
pub mod engine_light;
pub mod estimate_io;
pub mod estimator;
pub mod eval;
pub mod formats;
pub mod frame_loop;
pub mod gpu_scene;
pub mod hemisphere;
pub mod insert;
pub mod model;
pub mod output;
pub mod passes;
pub mod pool;
pub mod protocol;
pub mod readback;
pub mod renderer;
pub mod scene;
pub mod settings;
pub mod shaders;
pub mod sky;
pub mod stability;
pub mod study;
pub mod sun;
pub mod sun_search;
pub mod temporal;
pub mod twin_export;
pub mod vk;

pub use scene::MAX_LIGHTS;
