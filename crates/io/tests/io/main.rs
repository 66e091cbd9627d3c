//! The io crate's harness: scene files (and their hostile cases), capture folders, scene files
//! that give the sun as a time and a place, and the readers under random input (proptest).

mod capture_format;
mod fuzz;
mod photo_files;
mod scene_files;
mod scene_sun;
