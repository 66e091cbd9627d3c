//! The model crate's harness: what needs more than one module or data files. It runs
//! without any Vulkan loader (`VK_ICD_FILENAMES=/nonexistent cargo test -p sunsky-model`).
//! Tests for one module alone are that module's unit tests.

mod sun;
