//! sunsky's I/O layer: what comes from and goes to files, and the checks of what a user asks
//! for. Nothing here touches Vulkan.
//!
//! Brief overview, one concern a module:
//! - [`scene`]: TOML scene files, OBJ/MTL meshes, built-in shapes and the thesis's assets;
//! - [`capture`]: `sunsky-capture/1` folders (EXR textures, capture.json, PNG previews);
//! - [`estimate_io`]: the estimator's inputs from disk (captures, the thesis's PNG layout);
//! - [`photo`]: photos as the camera view, read strictly (photo mode);
//! - [`twin_export`]: the twin written for a path tracer (`sunsky twin`);
//! - [`protocol`]: the thesis's light-over-time protocols and its tables;
//! - [`settings`]: checks of settings, written once (`SettingError` names the field);
//! - [`output`]: atomic file writes, output names kept inside `--out`, bounded reads;
//! - [`bake_cache`]: the twin-bake cache's entries (photo mode), keyed and checksummed.

pub mod bake_cache;
pub mod capture;
pub mod estimate_io;
pub mod output;
pub mod photo;
pub mod protocol;
pub mod scene;
pub mod settings;
pub mod twin_export;
