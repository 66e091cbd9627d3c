//! A capture folder's error: which file, and what is wrong with it.

use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    #[error("{file}: {message}")]
    File { file: String, message: String },
}

pub(super) fn ferr(file: &Path, message: impl std::fmt::Display) -> CaptureError {
    CaptureError::File { file: file.display().to_string(), message: message.to_string() }
}
