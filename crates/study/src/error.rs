//! Errors in study files, located by file, line, column and key.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// A study file that cannot be run as written.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line, 0 when the error has no place in the file.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// Dotted key path (`bladders.initial_thickness`), empty when none applies.
    pub key: String,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        if !self.key.is_empty() {
            write!(f, ": key `{}`", self.key)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for InputError {}

/// The text of a study, sweep or optimisation file, or an error naming the file and why it
/// cannot be read (the one place this error is built).
pub fn read_study_text(path: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(path).map_err(|e| InputError {
        file: path.to_path_buf(),
        line: 0,
        column: 0,
        key: String::new(),
        message: format!("cannot read the file: {e}"),
    })
}

/// The source text of a study file, to turn byte offsets into lines, columns and keys.
#[derive(Debug, Clone)]
pub struct Source {
    /// Path of the file (as given).
    pub file: PathBuf,
    /// Its text.
    pub text: String,
}

impl Source {
    /// Wrap a file's text.
    pub fn new(file: &Path, text: String) -> Source {
        Source {
            file: file.to_path_buf(),
            text,
        }
    }

    /// 1-based (line, column) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before.rfind('\n').map_or(offset, |i| offset - i - 1) + 1;
        (line, col)
    }

    /// The base study a sweep or an optimisation names at `key` (its value `base`, relative to
    /// this file): its path and text, or an error at `base` if it cannot be read.
    pub fn read_base(
        &self,
        base: &crate::schema::Sp<String>,
        key: &str,
    ) -> Result<(PathBuf, String), InputError> {
        let path = self
            .file
            .parent()
            .unwrap_or(Path::new("."))
            .join(base.get_ref());
        match std::fs::read_to_string(&path) {
            Ok(text) => Ok((path, text)),
            Err(e) => Err(self.error_at(
                base.span(),
                key,
                format!("cannot read {}: {e}", path.display()),
            )),
        }
    }

    /// An error at a span with a known key.
    pub fn error_at(
        &self,
        span: Range<usize>,
        key: &str,
        message: impl Into<String>,
    ) -> InputError {
        let (line, column) = self.line_col(span.start);
        InputError {
            file: self.file.clone(),
            line,
            column,
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// An error with no place in the file.
    pub fn error(&self, key: &str, message: impl Into<String>) -> InputError {
        InputError {
            file: self.file.clone(),
            line: 0,
            column: 0,
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// The dotted key whose value contains `offset`: the last `[table]` header before it plus
    /// the `key =` of its line (TOML's own errors give a span, not a key).
    pub fn key_at(&self, offset: usize) -> String {
        let offset = offset.min(self.text.len());
        let mut table = String::new();
        let mut key = String::new();
        let mut pos = 0;
        for line in self.text.split_inclusive('\n') {
            if pos > offset {
                break;
            }
            let t = line.trim();
            if t.starts_with('[') {
                table = t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
                key.clear();
            } else if let Some((k, _)) = t.split_once('=')
                && !t.starts_with('#')
            {
                key = k.trim().trim_matches('"').to_string();
            }
            pos += line.len();
        }
        match (table.is_empty(), key.is_empty()) {
            (true, _) => key,
            (false, true) => table,
            (false, false) => format!("{table}.{key}"),
        }
    }

    /// A TOML parse or schema error, located and keyed.
    pub fn from_toml(&self, e: &toml::de::Error) -> InputError {
        let span = e.span().unwrap_or(0..0);
        let message = e.message().trim().to_string();
        let mut key = self.key_at(span.start);
        // "missing field `x`" is reported on the table that lacks it.
        if let Some(rest) = message.strip_prefix("missing field `")
            && let Some(field) = rest.split('`').next()
        {
            let table = key.split('.').next().unwrap_or("").to_string();
            key = if span.start == 0 && !self.text.trim_start().starts_with(&format!("[{field}")) {
                // A missing top-level section is reported at the start of the document.
                field.to_string()
            } else if table.is_empty() {
                field.to_string()
            } else {
                format!("{table}.{field}")
            };
        }
        // "unknown field `x`": the span is the key itself, unless the line parser saw another.
        if let Some(rest) = message.strip_prefix("unknown field `")
            && let Some(field) = rest.split('`').next()
            && !key.ends_with(field)
        {
            key = match key.split_once('.') {
                Some((table, _)) => format!("{table}.{field}"),
                None if key.is_empty() => field.to_string(),
                None => format!("{key}.{field}"),
            };
        }
        self.error_at(span, &key, message)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_columns_and_keys() {
        let s = Source::new(Path::new("x.toml"), "[a]\nb = 1\n\n[c]\nd = \"x\"\n".into());
        assert_eq!(s.line_col(0), (1, 1));
        assert_eq!(s.line_col(8), (2, 5));
        assert_eq!(s.key_at(9), "a.b");
        assert_eq!(s.key_at(s.text.find("\"x\"").unwrap()), "c.d");
    }
}
