//! placeholder (helper B replaces)
use super::{Model, ModelError};
pub fn parse_and_validate(_text: &str, path: &std::path::Path) -> Result<Model, ModelError> {
    Err(ModelError::Io {
        file: path.to_path_buf(),
        message: "not implemented".into(),
    })
}
