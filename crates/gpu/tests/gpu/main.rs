//! The GPU crate's harness: every shader module parses and validates (naga, spirv-val). The
//! pool, the passes and their barriers are tested where renderers use them (`sunsky-render`'s
//! harness), since a pass needs a renderer's targets to run.

mod shaders;
