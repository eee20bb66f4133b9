//! [`PomdpFileError`]: why a `.pomdp` file was refused, located by line and
//! column; and the conversion of byte offsets to both.

use std::fmt;
use std::path::PathBuf;

use crate::limits::echo;

/// Why a `.pomdp` file was refused.
#[derive(Debug, thiserror::Error)]
pub enum PomdpFileError {
    /// The file could not be read.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The file is larger than [`crate::limits::MAX_POMDP_FILE_BYTES`].
    #[error(
        "{}{bytes} bytes is over the cap of {cap} bytes for a .pomdp file (limits::MAX_POMDP_FILE_BYTES)",
        path_prefix(path)
    )]
    TooLarge {
        /// The file, when it was loaded from one.
        path: Option<PathBuf>,
        /// Its size.
        bytes: u64,
        /// The cap.
        cap: u64,
    },
    /// What is wrong, and where.
    #[error("{}line {line}, column {column}: {message}", path_prefix(path))]
    At {
        /// The file, when it was loaded from one.
        path: Option<PathBuf>,
        /// 1-based line.
        line: usize,
        /// 1-based column, in characters.
        column: usize,
        /// What was expected and what was found.
        message: String,
    },
}

fn path_prefix(path: &Option<PathBuf>) -> String {
    match path {
        Some(p) => format!("{}: ", p.display()),
        None => String::new(),
    }
}

impl PomdpFileError {
    /// The same error, naming the file it came from.
    pub(super) fn in_file(self, file: PathBuf) -> Self {
        match self {
            PomdpFileError::TooLarge { bytes, cap, .. } => PomdpFileError::TooLarge {
                path: Some(file),
                bytes,
                cap,
            },
            PomdpFileError::At {
                line,
                column,
                message,
                ..
            } => PomdpFileError::At {
                path: Some(file),
                line,
                column,
                message,
            },
            io => io,
        }
    }

    /// The 1-based line and column, if the error has a location.
    pub fn location(&self) -> Option<(usize, usize)> {
        match self {
            PomdpFileError::At { line, column, .. } => Some((*line, *column)),
            _ => None,
        }
    }
}

/// A located error before its line and column are known: a byte offset and
/// a message.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Located {
    pub at: usize,
    pub message: String,
}

impl Located {
    pub(super) fn new(at: usize, message: impl fmt::Display) -> Self {
        Located {
            at,
            message: message.to_string(),
        }
    }

    /// The error with its line and column in `text`.
    pub(super) fn resolve(self, text: &str) -> PomdpFileError {
        let (line, column) = line_column(text, self.at);
        PomdpFileError::At {
            path: None,
            line,
            column,
            message: self.message,
        }
    }
}

/// The 1-based line and column (in characters) of byte `offset` of `text`.
pub(super) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.bytes().filter(|&b| b == b'\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

/// What the file has at `offset`, for "found ...": its word there (cut to
/// [`crate::limits::MAX_ECHO`] characters), or "the end of the file".
pub(super) fn found_at(text: &str, offset: usize) -> String {
    let rest = text.get(offset..).unwrap_or("");
    let word: &str = rest.split(|c: char| c.is_whitespace()).next().unwrap_or("");
    if word.is_empty() {
        "the end of the file".to_owned()
    } else {
        format!("'{}'", echo(word))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_columns_are_one_based_and_count_characters() {
        let text = "ab\néé x\n";
        assert_eq!(line_column(text, 0), (1, 1));
        assert_eq!(line_column(text, 3), (2, 1));
        assert_eq!(line_column(text, text.find('x').unwrap()), (2, 4));
        assert_eq!(line_column(text, text.len()), (3, 1));
        assert_eq!(found_at(text, 3), "'éé'");
        assert_eq!(found_at(text, text.len()), "the end of the file");
    }
}
