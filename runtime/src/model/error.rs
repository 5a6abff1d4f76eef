//! placeholder (helper B replaces)
use std::path::PathBuf;
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{file}: {message}")]
    Io { file: PathBuf, message: String },
}
