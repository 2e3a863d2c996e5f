//! The file formats of the `telemark` command-line tool (issue #5).
//!
//! Everything a user hands to the tool is checked here, before any estimation starts, so a
//! mistake in a file is reported once, with the file, line and column or field, instead of
//! surfacing later as a diverging estimator. Every loader returns a typed [`FormatError`];
//! conditions the issue calls warnings come back as [`Warning`] data for the caller to print.
//!
//! - [`recording`]: one ski of one jump, CSV, units converted at load.
//! - [`plausibility`]: what a recording's sensors read against what sensors can read.
//! - [`hill`]: the hill's position and geometry, TOML or the built-in [`hill::CATALOGUE`].
//! - [`phases`]: the in-run phase boundaries and static windows of a recording, TOML.
//! - [`camp`]: a training camp manifest listing many recordings, TOML.
//! - [`field`]: the reference magnetic field in the hill frame (World Magnetic Model).
//! - [`noise`]: the noise options (`--noise`, `--gyro-noise`, …, and the manifest's keys).
//! - [`output`]: `attitude.csv`, `params.json`, `summary.csv`, all written atomically.
//! - [`provenance`]: what an output set was made from, for `batch --resume`.

pub mod camp;
mod error;
pub mod field;
pub mod hill;
pub mod mounting;
pub mod noise;
pub mod output;
pub mod phases;
pub mod plausibility;
pub mod provenance;
pub mod recording;
mod table;
pub mod truth;

pub(crate) use error::shown;
pub use error::{FormatError, Warning};

/// Byte offset → 1-based (line, character column), for TOML and UTF-8 error positions. A
/// leading byte-order mark is not counted: editors do not show it.
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let shown = before[line_start..].trim_start_matches('\u{feff}');
    (line, shown.chars().count() + 1)
}

/// Reads a whole file, telling a missing file apart from other read failures.
/// A file whose name ends in `.gz` is decompressed (gzip), so recordings can stay compressed.
pub(crate) fn read_bytes(path: &std::path::Path) -> Result<Vec<u8>, FormatError> {
    let bytes = std::fs::read(path).map_err(|source| FormatError::read(path, source))?;
    if path.extension().is_some_and(|e| e == "gz") {
        use std::io::Read;
        let mut text = Vec::new();
        flate2::read::GzDecoder::new(bytes.as_slice())
            .read_to_end(&mut text)
            .map_err(|source| FormatError::read(path, source))?;
        return Ok(text);
    }
    Ok(bytes)
}

/// The bytes of a text file as UTF-8, or where the first byte that is not.
pub(crate) fn utf8_text<'a>(
    path: &std::path::Path,
    bytes: &'a [u8],
) -> Result<&'a str, FormatError> {
    std::str::from_utf8(bytes).map_err(|e| {
        let valid = std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default();
        let (line, column) = line_col(valid, valid.len());
        FormatError::NotUtf8 {
            path: path.to_path_buf(),
            line,
            column,
        }
    })
}

/// Longest parser message kept: a parser may quote a whole value, which a file can make huge.
const MESSAGE_CHARS: usize = 200;

/// A parser's message, one line and at most [`MESSAGE_CHARS`] characters, each value it quotes
/// (in `"` or `` ` ``) shortened to [`error::EXCERPT_CHARS`], so that what follows the value
/// (`expected f64`) is kept.
fn short_message(message: &str) -> String {
    let one_line = message.split_whitespace().collect::<Vec<_>>().join(" ");
    let mut out = String::new();
    let mut quote = None;
    let mut quoted = 0;
    let mut escaped = false;
    for c in one_line.chars() {
        match quote {
            None => {
                if c == '"' || c == '`' {
                    quote = Some(c);
                    quoted = 0;
                }
                out.push(c);
            }
            Some(q) if c == q && !escaped => {
                quote = None;
                if quoted > error::EXCERPT_CHARS {
                    out.push('…');
                }
                out.push(c);
            }
            Some(_) => {
                quoted += 1;
                if quoted <= error::EXCERPT_CHARS {
                    out.push(c);
                }
            }
        }
        escaped = c == '\\' && !escaped;
    }
    error::shortened(&out, MESSAGE_CHARS)
}

/// Parses TOML into `T`, turning a parse or schema error into a located [`FormatError`].
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
    text: &str,
) -> Result<T, FormatError> {
    toml::from_str(text).map_err(|e| {
        let (line, column) = e.span().map_or((1, 1), |s| line_col(text, s.start));
        FormatError::Toml {
            path: path.to_path_buf(),
            line,
            column,
            message: short_message(e.message()),
        }
    })
}

/// Parses JSON into `T`, turning a parse or schema error into a located [`FormatError`].
pub(crate) fn parse_json<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
    bytes: &[u8],
) -> Result<T, FormatError> {
    let text = utf8_text(path, bytes)?;
    serde_json::from_str(text).map_err(|e| {
        let message = e.to_string();
        // serde_json appends the position, which the message already starts with.
        let message = message
            .rsplit_once(" at line ")
            .map_or(message.as_str(), |(m, _)| m);
        // serde_json counts the column in bytes; the message counts characters.
        let line_start: usize = text
            .split_inclusive('\n')
            .take(e.line().saturating_sub(1))
            .map(str::len)
            .sum();
        let (line, column) = line_col(text, line_start + e.column().saturating_sub(1));
        FormatError::Json {
            path: path.to_path_buf(),
            line,
            column,
            message: short_message(message),
        }
    })
}

/// Line of a spanned TOML value.
pub(crate) fn span_line<T>(text: &str, v: &toml::Spanned<T>) -> usize {
    line_col(text, v.span().start).0
}

#[cfg(test)]
pub(crate) mod testutil {
    use std::path::PathBuf;

    /// Writes `text` to `name` (folders created) inside `dir`.
    pub fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
        let p = dir.path().join(name);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).unwrap();
        }
        std::fs::write(&p, text).unwrap();
        p
    }

    /// A fresh temporary directory, removed when dropped.
    pub fn dir() -> tempfile::TempDir {
        tempfile::tempdir().unwrap()
    }
}
