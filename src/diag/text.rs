//! Reading a text input file (a path → its text, or why not): the one place that tells a file
//! that cannot be read (I/O, exit 2) from one whose bytes are not text (content, exit 1).

use std::path::Path;

use miette::Diagnostic;
use thiserror::Error;

/// Why a text file could not be read as text.
#[derive(Debug, Error, Diagnostic)]
pub enum TextFileError {
    /// The file could not be read (missing, a directory, no permission).
    #[error("cannot read `{path}`")]
    #[diagnostic(
        code(stlc::io::read_failed),
        help("check the path and its permissions")
    )]
    Io {
        /// The path.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not UTF-8 text: a binary file given where a TOML, JSON or CSV file is
    /// expected.
    #[error(
        "`{path}` is not UTF-8 text: invalid byte at offset {offset} (line {line}, column {column})"
    )]
    #[diagnostic(
        code(stlc::io::not_utf8),
        help("give the text file (TOML, JSON or CSV), saved as UTF-8")
    )]
    NotUtf8 {
        /// The path.
        path: String,
        /// Byte offset of the first invalid byte.
        offset: usize,
        /// Its line, from 1.
        line: usize,
        /// Its column in bytes, from 1.
        column: usize,
    },
}

impl TextFileError {
    /// Whether the file could not be read at all (exit code 2), rather than read and refused.
    pub fn is_io(&self) -> bool {
        matches!(self, TextFileError::Io { .. })
    }
}

/// Reads `path` as UTF-8 text.
pub fn read_text(path: &Path) -> Result<String, TextFileError> {
    let shown = || path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| TextFileError::Io {
        path: shown(),
        source,
    })?;
    String::from_utf8(bytes).map_err(|e| {
        let offset = e.utf8_error().valid_up_to();
        let before = e.as_bytes().get(..offset).unwrap_or_default();
        let line_start = before
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |i| i + 1);
        TextFileError::NotUtf8 {
            path: shown(),
            offset,
            line: before.iter().filter(|&&b| b == b'\n').count() + 1,
            column: offset - line_start + 1,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_bytes_are_located() {
        let path = std::env::temp_dir().join(format!("stlc-text-{}.toml", std::process::id()));
        std::fs::write(&path, b"a = 1\nb = \xff\xfe\n").unwrap();
        let err = read_text(&path).unwrap_err();
        std::fs::remove_file(&path).ok();
        assert!(!err.is_io());
        let TextFileError::NotUtf8 {
            offset,
            line,
            column,
            ..
        } = err
        else {
            panic!("{err:?}");
        };
        assert_eq!((offset, line, column), (10, 2, 5));
    }
}
