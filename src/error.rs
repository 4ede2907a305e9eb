//! Errors a user can cause, each with the place in the scene file it comes from.

use std::path::{Path, PathBuf};

/// An error in a scene file (or a file it refers to), located in the scene file, or in a
/// command-line override of it ([`crate::scene::overrides`]). Displays as
/// `file:line:column: message`, or `--set KEY=VALUE: message` for an override.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SceneError {
    pub file: PathBuf,
    /// 1-based line (0 when the error is in `argument`).
    pub line: usize,
    /// 1-based column, in characters (0 when the error is in `argument`).
    pub column: usize,
    pub message: String,
    /// The command-line argument the error is in (`--set KEY=VALUE`), when it is not in the
    /// file.
    pub argument: Option<String>,
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.argument {
            Some(argument) => write!(f, "{argument}: {}", self.message),
            None => write!(f, "{}:{}:{}: {}", self.file.display(), self.line, self.column, self.message),
        }
    }
}

impl std::error::Error for SceneError {}

/// Maps byte offsets of a source text to 1-based line and column numbers, and the offsets
/// [`SourceMap::argument_offset`] gives to what command-line arguments add to the text.
#[derive(Debug, Clone)]
pub struct SourceMap {
    file: PathBuf,
    text: String,
    line_starts: Vec<usize>,
    /// The arguments (as shown in errors) that offsets from `ARGUMENT_OFFSETS` on stand for.
    arguments: Vec<String>,
}

/// The offset of the first argument's: far past any text, so that no offset into the text
/// is mistaken for an argument.
const ARGUMENT_OFFSETS: usize = usize::MAX / 2;

impl SourceMap {
    #[must_use]
    pub fn new(file: &Path, text: &str) -> Self {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Self { file: file.to_path_buf(), text: text.to_owned(), line_starts, arguments: Vec::new() }
    }

    /// This map with `arguments` (each as shown in errors, e.g. `--set Render.width=800`):
    /// an error at [`SourceMap::argument_offset`]`(i)` names `arguments[i]` instead of a line.
    #[must_use]
    pub fn with_arguments(mut self, arguments: Vec<String>) -> Self {
        self.arguments = arguments;
        self
    }

    /// The offset that stands for argument `index` of [`SourceMap::with_arguments`].
    #[must_use]
    pub fn argument_offset(index: usize) -> usize {
        ARGUMENT_OFFSETS + index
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

    /// A located error at byte `offset`, or in the argument that `offset` stands for.
    #[must_use]
    pub fn error(&self, offset: usize, message: impl Into<String>) -> SceneError {
        if let Some(argument) = offset.checked_sub(ARGUMENT_OFFSETS).and_then(|i| self.arguments.get(i)) {
            return SceneError { file: self.file.clone(), line: 0, column: 0, message: message.into(), argument: Some(argument.clone()) };
        }
        let (line, column) = self.line_column(offset);
        SceneError { file: self.file.clone(), line, column, message: message.into(), argument: None }
    }
}

/// `["a", "b", "c"]` → `"a, b or c"` (the choices of a message).
#[must_use]
pub(crate) fn sentence(items: Vec<String>) -> String {
    match items.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}
