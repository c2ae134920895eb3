//! Checkpoint files: a run's whole state, stored exactly and written durably.
//!
//! Layout: the 16-byte magic `SPHEROID-CKPT-1\n`, the payload length (u64,
//! little-endian), the payload's 64-bit FNV-1a checksum (u64, little-endian),
//! then the payload: the state in CBOR (RFC 8949). CBOR keeps every `f64`
//! bit for bit, infinities and NaN included (JSON turns them into `null` and
//! does not promise exact round trips), so a resumed run continues exactly.
//! The length and checksum turn a truncated or damaged file into an error
//! that names the file, before anything is decoded.
//!
//! Writing is durable and atomic: the bytes go to a temporary file in the same
//! folder, which is flushed to disk (`fsync`) and renamed over the old
//! checkpoint, and the folder is flushed too. Until the rename the previous
//! checkpoint stays whole; after it the new one is complete.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 16] = b"SPHEROID-CKPT-1\n";
const HEADER: usize = 32;

/// A checkpoint that cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read or written.
    #[error("{}: {source}", file.display())]
    Io {
        /// The checkpoint file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a whole checkpoint of this state (header, length,
    /// checksum, decoding, or the state's own consistency).
    #[error("{}: not a valid checkpoint: {msg}", file.display())]
    Invalid {
        /// The checkpoint file.
        file: PathBuf,
        /// What is wrong.
        msg: String,
    },
}

fn invalid(file: &Path, msg: impl Into<String>) -> CheckpointError {
    CheckpointError::Invalid {
        file: file.to_path_buf(),
        msg: msg.into(),
    }
}

/// The bytes of a checkpoint of `state`.
pub fn encode<T: Serialize>(state: &T) -> Result<Vec<u8>, String> {
    let mut payload = Vec::new();
    ciborium::into_writer(state, &mut payload).map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(HEADER + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crate::sys::fnv1a(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Decode checkpoint bytes read from `file` (named in errors).
pub fn decode<T: DeserializeOwned>(bytes: &[u8], file: &Path) -> Result<T, CheckpointError> {
    if bytes.len() < HEADER || &bytes[..16] != MAGIC {
        return Err(invalid(
            file,
            "missing the SPHEROID-CKPT-1 header (not a spheroid checkpoint, or truncated)",
        ));
    }
    let word = |at: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[at..at + 8]);
        u64::from_le_bytes(b)
    };
    let (len, sum) = (word(16), word(24));
    let payload = &bytes[HEADER..];
    if payload.len() as u64 != len {
        return Err(invalid(
            file,
            format!(
                "truncated or padded: {} payload bytes, header says {len}",
                payload.len()
            ),
        ));
    }
    if crate::sys::fnv1a(payload) != sum {
        return Err(invalid(file, "checksum mismatch (the file is damaged)"));
    }
    ciborium::from_reader(payload).map_err(|e| invalid(file, e.to_string()))
}

/// A checkpoint file's bytes, for [`decode`] (a folder in its place is
/// refused as such).
pub fn read(file: &Path) -> Result<Vec<u8>, CheckpointError> {
    if file.is_dir() {
        return Err(invalid(file, "is a folder, not a file"));
    }
    std::fs::read(file).map_err(|source| CheckpointError::Io {
        file: file.to_path_buf(),
        source,
    })
}

/// Write a checkpoint file durably and atomically (see the module docs).
pub fn save<T: Serialize>(state: &T, file: &Path) -> Result<(), CheckpointError> {
    let io = |source| CheckpointError::Io {
        file: file.to_path_buf(),
        source,
    };
    let bytes = encode(state).map_err(|e| io(std::io::Error::other(e)))?;
    crate::io::write_durably(file, &bytes).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_every_float_bit() {
        let xs = vec![
            f64::NEG_INFINITY,
            f64::INFINITY,
            0.1 + 0.2,
            -0.0,
            1e-310,
            f64::MAX,
            2.0749999999998825,
        ];
        let bytes = encode(&xs).unwrap();
        let back: Vec<f64> = decode(&bytes, Path::new("x")).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&xs), bits(&back));
        let nan: f64 = decode(&encode(&f64::NAN).unwrap(), Path::new("x")).unwrap();
        assert!(nan.is_nan());
    }

    #[test]
    fn damage_is_detected_and_named() {
        let bytes = encode(&vec![1.0f64; 100]).unwrap();
        let p = Path::new("run/ck");
        let trunc = decode::<Vec<f64>>(&bytes[..bytes.len() - 3], p).unwrap_err();
        assert!(trunc.to_string().contains("run/ck") && trunc.to_string().contains("truncated"));
        let mut flipped = bytes.clone();
        flipped[HEADER + 10] ^= 1;
        let e = decode::<Vec<f64>>(&flipped, p).unwrap_err().to_string();
        assert!(e.contains("checksum"), "{e}");
        let e = decode::<Vec<f64>>(b"{\"json\": 1}", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("header"), "{e}");
        // A well-formed file of the wrong shape is an error, not a panic.
        let other = encode(&"text").unwrap();
        assert!(decode::<Vec<f64>>(&other, p).is_err());
    }

    /// Layers are stored as they were before they had a type: the depth as
    /// a `u32`, 0 for no layer; a checkpoint written with `Vec<u32>` layers
    /// loads into `Vec<Layer>`.
    #[test]
    fn layers_keep_their_u32_encoding() {
        use crate::tissue::Layer;
        let raw: Vec<u32> = vec![0, 1, 2, 7, 0, 3];
        let layers: Vec<Layer> = raw
            .iter()
            .map(|&l| if l == 0 { Layer::NONE } else { Layer::new(l) })
            .collect();
        assert_eq!(encode(&layers).unwrap(), encode(&raw).unwrap());
        let back: Vec<Layer> = decode(&encode(&raw).unwrap(), Path::new("x")).unwrap();
        assert_eq!(back, layers);
    }
}
