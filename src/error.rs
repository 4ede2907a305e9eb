//! Errors a user can cause, each with the place in the scene file it comes from.

use std::path::{Path, PathBuf};

/// An error in a scene file (or a file it refers to), located in the scene file.
/// Displays as `file:line:column: message`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}:{line}:{column}: {message}", file.display())]
pub struct SceneError {
    pub file: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    pub message: String,
}

/// Maps byte offsets of a source text to 1-based line and column numbers.
#[derive(Debug, Clone)]
pub struct SourceMap {
    file: PathBuf,
    text: String,
    line_starts: Vec<usize>,
}

impl SourceMap {
    #[must_use]
    pub fn new(file: &Path, text: &str) -> Self {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Self { file: file.to_path_buf(), text: text.to_owned(), line_starts }
    }

    #[must_use]
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// (line, column) of a byte offset; offsets past the end map to the end.
    #[must_use]
    pub fn line_column(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = self.line_starts.partition_point(|&s| s <= offset) - 1;
        let mut start = self.line_starts[line];
        // A byte order mark is invisible in editors: columns of the first line start after it.
        if line == 0 && self.text.starts_with('\u{feff}') && offset >= '\u{feff}'.len_utf8() {
            start = '\u{feff}'.len_utf8();
        }
        let mut end = offset;
        while !self.text.is_char_boundary(end) {
            end -= 1;
        }
        (line + 1, self.text[start..end].chars().count() + 1)
    }

    /// A located error at byte `offset`.
    #[must_use]
    pub fn error(&self, offset: usize, message: impl Into<String>) -> SceneError {
        let (line, column) = self.line_column(offset);
        SceneError { file: self.file.clone(), line, column, message: message.into() }
    }
}
