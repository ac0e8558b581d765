//! `[study] kind`: which command runs a study file, read before the rest of it.

use crate::error::{self, InputError};
use crate::schema;
use std::path::Path;

/// The kind of a study file (`[study] kind`, default `simulate`), read once so that the
/// command line can hand the file to the crate that runs it. A kind that is not one of the
/// four is a located error; the rest of the file is checked by that crate.
pub fn study_kind(path: &Path) -> Result<schema::StudyKind, InputError> {
    let text = error::read_study_text(path)?;
    let src = error::Source::new(path, text.clone());
    Ok(declared_kind(&src, &text)?.map_or(schema::StudyKind::Simulate, |k| *k.get_ref()))
}

/// `[study] kind` of a study text as written, with its place (None when not given).
pub(crate) fn declared_kind(
    src: &error::Source,
    text: &str,
) -> Result<Option<schema::Sp<schema::StudyKind>>, InputError> {
    #[derive(serde::Deserialize)]
    struct Head {
        study: Option<StudyHead>,
    }
    #[derive(serde::Deserialize)]
    struct StudyHead {
        kind: Option<schema::Sp<schema::StudyKind>>,
    }
    let head: Head = toml::from_str(text).map_err(|e| src.from_toml(&e))?;
    Ok(head.study.and_then(|s| s.kind))
}
