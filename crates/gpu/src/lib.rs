//! sunsky's Vulkan layer: the device, memory and submission, and the passes that record
//! into them. It knows scenes (to upload them) and the model's light records, not what a
//! renderer does with them (`sunsky-render`).
//!
//! Brief overview, one concern a module:
//! - [`vk`]: the Vulkan core: instance, validation counters, device, queue, allocator, and
//!   the counted `cmd_*` recorders;
//! - [`formats`]: every format rendered to or read back, with its texel type;
//! - [`pool`]: the one image pool (every target, array and staging buffer), and the transient
//!   pool that keeps resources between pools made one after another, keyed by description;
//! - [`readback`]: the timeline-semaphore submission ring and typed readback;
//! - [`gpu_scene`]: a scene's buffers and textures on the GPU;
//! - [`passes`]: one module per pass (G-buffer, shadow maps, fullscreen passes, insertion,
//!   composite, capture surface, bounce light), and [`passes::sync`], barriers derived from
//!   each pass's declared uses;
//! - [`shaders`]: the SPIR-V of `shaders/`, compiled by build.rs.

pub mod formats;
pub mod gpu_scene;
pub mod passes;
pub mod pool;
pub mod readback;
pub mod shaders;
pub mod vk;
