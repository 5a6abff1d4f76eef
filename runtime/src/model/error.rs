//! Errors of reading a model file.
//!
//! Every error found in the text of a model file is a [`ModelError::Invalid`]: the file, the
//! 1-based line and column of the offending value, what is wrong, and what to change. Its
//! `Display` is the form a compiler uses, so editors and terminals can jump to it:
//!
//! ```text
//! models/broken.toml:14:10: body `beam2`: `length` must be positive, got -10
//!   fix: give the beam's length in metres, e.g. `length = 10.0`
//! ```

use std::path::{Path, PathBuf};

/// What went wrong with a model file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{file}: {message}")]
    Io { file: PathBuf, message: String },
    /// The text is not a valid model; `line:column` (1-based, columns in characters) points at
    /// the offending value, key or table header.
    #[error("{file}:{line}:{column}: {message}\n  fix: {fix}")]
    Invalid {
        kind: ErrorKind,
        file: PathBuf,
        line: usize,
        column: usize,
        message: String,
        fix: String,
    },
}

/// The class of a [`ModelError::Invalid`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// Not TOML (unterminated string, duplicate key, ...).
    Syntax,
    /// A required key or table is absent.
    Missing,
    /// A key that the table does not take.
    Unknown,
    /// A value of the wrong TOML type (a string for a number, ...) or an unknown choice.
    Type,
    /// A value out of its range or inconsistent with another (negative length, xi range, ...).
    Value,
    /// A name that is malformed, duplicated or refers to nothing.
    Name,
    /// The body tree: no root, several roots, a cycle.
    Tree,
}

impl ModelError {
    /// The file the error is about.
    pub fn file(&self) -> &Path {
        match self {
            ModelError::Io { file, .. } | ModelError::Invalid { file, .. } => file,
        }
    }

    /// 1-based line of the offending text (`None` for I/O errors).
    pub fn line(&self) -> Option<usize> {
        match self {
            ModelError::Io { .. } => None,
            ModelError::Invalid { line, .. } => Some(*line),
        }
    }

    /// 1-based column, in characters (`None` for I/O errors).
    pub fn column(&self) -> Option<usize> {
        match self {
            ModelError::Io { .. } => None,
            ModelError::Invalid { column, .. } => Some(*column),
        }
    }

    /// What is wrong, without position and fix.
    pub fn message(&self) -> &str {
        match self {
            ModelError::Io { message, .. } | ModelError::Invalid { message, .. } => message,
        }
    }

    /// What to change (`None` for I/O errors).
    pub fn fix(&self) -> Option<&str> {
        match self {
            ModelError::Io { .. } => None,
            ModelError::Invalid { fix, .. } => Some(fix),
        }
    }

    /// The class of the error (`None` for I/O errors).
    pub fn kind(&self) -> Option<ErrorKind> {
        match self {
            ModelError::Io { .. } => None,
            ModelError::Invalid { kind, .. } => Some(*kind),
        }
    }
}

/// 1-based `(line, column)` of byte `offset` in `text`; the column counts characters.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}
