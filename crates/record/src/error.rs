//! What can go wrong with a recording, for every module that writes one.

use std::path::PathBuf;

/// A recording that could not be opened or written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The `.rrd` file could not be created.
    #[error("cannot write the recording {path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The SDK refused the stream.
    #[error("cannot start the recording: {0}")]
    Stream(String),
}

impl RecordError {
    /// The SDK's error `e` as a [`RecordError::Stream`].
    pub(crate) fn stream(e: impl std::fmt::Display) -> RecordError {
        RecordError::Stream(e.to_string())
    }
}
