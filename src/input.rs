//! Bounded reads of input files: no spec, table, series or result file is read past a size
//! cap, so a path like `/dev/zero` or a runaway file ends in an error, not in exhausted memory.

use crate::error::{Error, Result};
use std::io::Read;
use std::path::Path;

/// Reads at most `limit` bytes of `path` as UTF-8 text.
///
/// # Errors
/// [`Error::Io`] naming `path` when it cannot be opened or read, holds more than `limit`
/// bytes (reading stops at `limit + 1`), or is not UTF-8.
pub fn read_text(path: &Path, limit: u64) -> Result<String> {
    let bytes = read_bytes(path, limit)?;
    String::from_utf8(bytes).map_err(|e| {
        Error::io(path, std::io::Error::new(std::io::ErrorKind::InvalidData, format!("not UTF-8 text: {e}")))
    })
}

/// Reads at most `limit` bytes of `path`.
///
/// # Errors
/// [`Error::Io`] naming `path` when it cannot be opened or read or holds more than `limit`
/// bytes.
pub fn read_bytes(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes).map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(Error::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::FileTooLarge,
                format!("larger than the limit of {} MiB for this kind of file", limit >> 20),
            ),
        ));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 8, defect 14: `/dev/zero` is read up to the cap, then refused naming the path.
    #[test]
    fn reads_are_capped() {
        let e = read_text(Path::new("/dev/zero"), 1 << 16).unwrap_err().to_string();
        assert!(e.contains("/dev/zero") && e.contains("limit"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, "héllo").unwrap();
        assert_eq!(read_text(&p, 6).unwrap(), "héllo");
        assert!(read_text(&p, 5).is_err());
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        assert!(read_text(&p, 100).unwrap_err().to_string().contains("UTF-8"));
    }
}
