//! Retained learning state (the IEC 61131 "retain" idea): a learner's snapshot on disk,
//! written atomically and refused whole when it is not exactly what was written.
//!
//! # File format (little-endian)
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `ECSRETN\0` |
//! | 8 | 2 | format version ([`VERSION`]) |
//! | 10 | 2 | reserved, 0 |
//! | 12 | 4 | kind tag: which learner the payload belongs to ([`Retained::kind`]) |
//! | 16 | 8 | episodes learned when written |
//! | 24 | 4 | payload length `n` |
//! | 28 | n | payload (the learner's own versioned, checksummed snapshot) |
//! | 28+n | 4 | CRC-32 (IEEE) of bytes `0..28+n` |
//!
//! # Guarantees
//! - [`save`] writes a temporary file beside the target, `fsync`s it, renames it over the
//!   target and `fsync`s the directory: after a crash the file is either the old one or the
//!   new one, never a mix (POSIX rename is atomic within a file system).
//! - [`load`] returns the payload only after the magic, version, length and checksum all
//!   agree; any failure is a [`RetainError`] naming the file and what is wrong. A missing file
//!   is `Ok(None)` (first start), not an error.
//! - The payload is opaque here; the learner validates it again (shape, feature digest, its
//!   own checksum, finite weights) before it changes anything.
//!
//! File I/O is not for the scan's hot path: the caller persists between scans (the training
//! loop does so at episode boundaries and at shutdown).

use std::path::{Path, PathBuf};

/// Magic bytes at offset 0.
pub const MAGIC: [u8; 8] = *b"ECSRETN\0";
/// Format version written and accepted.
pub const VERSION: u16 = 1;
const HEADER_LEN: usize = 28;
/// Largest payload accepted (bytes): far above any learner of this crate (a few hundred kB).
pub const MAX_PAYLOAD: usize = 64 << 20;

/// A retained learner state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Retained {
    /// Which learner the payload belongs to (e.g. a digest of its shape); a file of another
    /// kind is refused by [`load_expecting`].
    pub kind: u32,
    /// Episodes learned when written.
    pub episodes: u64,
    /// The learner's snapshot.
    pub payload: Vec<u8>,
}

/// Why a retain file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RetainError {
    /// Reading the file failed.
    #[error("{file}: cannot read retain file: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Writing, syncing or renaming failed.
    #[error("{file}: cannot write retain file: {source}")]
    Write {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a retain file, is truncated, or its checksum does not match.
    #[error("{file}: corrupt retain file: {what}; refusing to load it")]
    Corrupt {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// The file is intact but belongs to another format version or another learner.
    #[error("{file}: retain file does not match this learner: {what}; refusing to load it")]
    Mismatch {
        /// The file.
        file: PathBuf,
        /// What differs.
        what: String,
    },
}

/// CRC-32 (IEEE 802.3, reflected, as zlib/PNG): the learner crate's implementation.
pub fn crc32(data: &[u8]) -> u32 {
    learner::snapshot::crc32(data)
}

/// The bytes of a retain file for `r`.
pub fn encode(r: &Retained) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + r.payload.len() + 4);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&r.kind.to_le_bytes());
    out.extend_from_slice(&r.episodes.to_le_bytes());
    out.extend_from_slice(&(r.payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&r.payload);
    let crc = crc32(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Parse the bytes of a retain file (`file` names it in errors).
///
/// # Errors
/// [`RetainError::Corrupt`] or [`RetainError::Mismatch`] (version).
pub fn decode(bytes: &[u8], file: &Path) -> Result<Retained, RetainError> {
    let corrupt = |what: String| RetainError::Corrupt {
        file: file.to_owned(),
        what,
    };
    if bytes.len() < HEADER_LEN + 4 {
        return Err(corrupt(format!(
            "{} bytes, shorter than the {}-byte header and checksum",
            bytes.len(),
            HEADER_LEN + 4
        )));
    }
    if bytes[..8] != MAGIC {
        return Err(corrupt("bad magic (not an ecoscan retain file)".to_owned()));
    }
    let u16_at = |o: usize| u16::from_le_bytes([bytes[o], bytes[o + 1]]);
    let u32_at =
        |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let len = u32_at(24) as usize;
    if len > MAX_PAYLOAD || bytes.len() != HEADER_LEN + len + 4 {
        return Err(corrupt(format!(
            "payload length {len} does not match the file's {} bytes (truncated or padded)",
            bytes.len()
        )));
    }
    let body = HEADER_LEN + len;
    let stored = u32_at(body);
    let computed = crc32(&bytes[..body]);
    if stored != computed {
        return Err(corrupt(format!(
            "checksum mismatch (stored {stored:#010x}, computed {computed:#010x})"
        )));
    }
    let version = u16_at(8);
    if version != VERSION {
        return Err(RetainError::Mismatch {
            file: file.to_owned(),
            what: format!("format version {version}, this build reads {VERSION}"),
        });
    }
    let mut episodes = [0u8; 8];
    episodes.copy_from_slice(&bytes[16..24]);
    Ok(Retained {
        kind: u32_at(12),
        episodes: u64::from_le_bytes(episodes),
        payload: bytes[HEADER_LEN..body].to_vec(),
    })
}

/// Write `r` to `path` atomically with [`crate::fsio::write_atomic`]: temp file beside it,
/// fsync, rename, fsync of the directory.
///
/// # Errors
/// [`RetainError::Write`] naming the file that failed.
pub fn save(path: &Path, r: &Retained) -> Result<(), RetainError> {
    crate::fsio::write_atomic(path, &encode(r)).map_err(|e| RetainError::Write {
        file: e.file,
        source: e.source,
    })
}

/// Read a retain file; `Ok(None)` when it does not exist.
///
/// # Errors
/// [`RetainError`] naming the file.
pub fn load(path: &Path) -> Result<Option<Retained>, RetainError> {
    match std::fs::read(path) {
        Ok(bytes) => decode(&bytes, path).map(Some),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(RetainError::Read {
            file: path.to_owned(),
            source,
        }),
    }
}

/// [`load`], refusing a file of another `kind` or payload length.
///
/// # Errors
/// As [`load`], plus [`RetainError::Mismatch`].
pub fn load_expecting(
    path: &Path,
    kind: u32,
    payload_len: usize,
) -> Result<Option<Retained>, RetainError> {
    let Some(r) = load(path)? else {
        return Ok(None);
    };
    if r.kind != kind {
        return Err(RetainError::Mismatch {
            file: path.to_owned(),
            what: format!("learner kind {:#010x}, expected {kind:#010x}", r.kind),
        });
    }
    if r.payload.len() != payload_len {
        return Err(RetainError::Mismatch {
            file: path.to_owned(),
            what: format!(
                "snapshot of {} bytes, this learner's has {payload_len}",
                r.payload.len()
            ),
        });
    }
    Ok(Some(r))
}
