//! Reading inputs and writing outputs atomically, so that no half-written file is ever left
//! behind.

use crate::error::{Error, Result};
use std::path::Path;

/// Read a UTF-8 file; `-` reads standard input.
pub fn read_text(path: &str) -> Result<String> {
    let read_err = |message: String| Error::Read { path: path.to_string(), message };
    if path == "-" {
        let mut s = String::new();
        return std::io::Read::read_to_string(&mut std::io::stdin(), &mut s)
            .map(|_| s)
            .map_err(|e| read_err(format!("cannot read standard input: {e}")));
    }
    let bytes = std::fs::read(path).map_err(|e| read_err(format!("cannot read `{path}`: {e}")))?;
    String::from_utf8(bytes)
        .map_err(|e| read_err(format!("`{path}` is not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to())))
}

/// Read a file's exact bytes (for signatures, which cover bytes, not text); `-` reads standard
/// input.
pub fn read_bytes(path: &str) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    let result = if path == "-" {
        std::io::Read::read_to_end(&mut std::io::stdin(), &mut bytes).map(|_| ())
    } else {
        std::fs::read(path).map(|b| bytes = b)
    };
    result.map(|()| bytes).map_err(|e| Error::Read { path: path.to_string(), message: format!("cannot read `{path}`: {e}") })
}

/// The bytes read from `path` as UTF-8 text, with the same error as [`read_text`].
pub fn utf8<'a>(path: &str, bytes: &'a [u8]) -> Result<&'a str> {
    std::str::from_utf8(bytes).map_err(|e| Error::Read {
        path: path.to_string(),
        message: format!("`{path}` is not UTF-8 text (invalid byte at offset {})", e.valid_up_to()),
    })
}

/// Write a file atomically: to a temporary sibling first, then rename over the target.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.safespec-tmp-{}", std::process::id()));
    let result = std::fs::write(&tmp, contents).and_then(|()| std::fs::rename(&tmp, path));
    if let Err(source) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::Write { path: path.display().to_string(), source });
    }
    Ok(())
}

/// Serialise `v` as pretty JSON plus a newline, with object keys sorted (through
/// [`serde_json::Value`]), as every report file and `--format json` output is printed.
pub fn to_json<T: serde::Serialize + ?Sized>(v: &T) -> String {
    let mut s = serde_json::to_value(v).and_then(|v| serde_json::to_string_pretty(&v)).unwrap_or_default();
    s.push('\n');
    s
}
