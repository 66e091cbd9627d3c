//! Empty on purpose. This crate exists only for its build script: link directives printed by a
//! dependency's build script reach every binary that depends on it, including sunsky's own
//! `build.rs` (which runs shaderc). A build script cannot add link flags to itself.
