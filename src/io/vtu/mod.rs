//! VTK XML unstructured grids (`.vtu`) with polyhedral cells, and `.pvd` collections.
//!
//! **Writing.** One `VTK_POLYHEDRON` (type 42) cell per live cell, in
//! [`Mesh::cells`](crate::mesh::Mesh::cells) order; the points are the live vertices, renumbered densely in
//! [`Mesh::vertices`](crate::mesh::Mesh::vertices) order. A polyhedron is stored in the classic encoding that
//! ParaView and VTK ≥ 9 read: `connectivity`/`offsets` list each cell's distinct
//! points, and `faces`/`faceoffsets` give, per cell, the stream
//! `n_faces, (n_pts, p_1 … p_n)…` with `faceoffsets[i]` the *end* of cell `i`'s
//! stream. VTK wants every face loop of a polyhedron ordered so that its
//! right-hand normal points out of that cell, so a face with `Σ = −1` in a cell
//! is written reversed. [`write()`] writes ASCII with the shortest text that reads
//! back to the same `f64`; [`write_with`] can also write appended raw binary or
//! zlib-compressed binary (ParaView's default, about a third of the ASCII size).
//! Every encoding round-trips positions bit for bit. Integer arrays are `Int32`
//! when their values fit. A `cell_id` array (the cell's handle) is always added
//! to the caller's arrays.
//!
//! **Reading.** [`read`] accepts the classic encoding and the one VTK ≥ 9.4
//! writes (`face_connectivity`, `face_offsets`, `polyhedron_to_faces`,
//! `polyhedron_offsets`), with data in `ascii`, inline `binary` (base64) or
//! `appended` (raw or base64) form, uncompressed or zlib-compressed (ParaView's
//! default); other compressors are refused by name. The shared topology is
//! rebuilt: two face loops of different cells with the same vertex set are one
//! face (they must run in opposite directions); a loop used by one cell only is
//! an exterior face. Each cell's `Σ` comes from the direction of its own loop
//! (VTK orients loops outward), edges from consecutive loop vertices. Points no
//! cell uses are dropped (the others keep their order); cells keep file order,
//! so cell `i` of the file is `CellId(i)`. The result is validated, and every
//! problem is an [`InputError`](crate::io::InputError) that names the file.

mod base64;
mod read;
mod write;
mod xml;

pub use read::{parse_with, read, read_with};
/// Per-cell arrays read from a file: name and values, cell `i` = `CellId(i)`.
pub type CellData = Vec<(String, CellValues)>;
pub use write::{to_bytes, to_string, write, write_pvd, write_with, Encoding};

/// VTK's cell type number of a general polyhedron.
pub const VTK_POLYHEDRON: u8 = 42;

/// One column of per-cell data, one entry per live cell in [`Mesh::cells`](crate::mesh::Mesh::cells) order.
#[derive(Clone, Debug, PartialEq)]
pub enum CellValues {
    /// Written as `Float64`.
    Float64(Vec<f64>),
    /// Written as `Int32` when every value fits, else `Int64`.
    Int64(Vec<i64>),
    /// Written as `UInt8` (flags: `From<Vec<bool>>` gives 0 and 1).
    UInt8(Vec<u8>),
}

impl CellValues {
    /// Number of entries.
    pub fn len(&self) -> usize {
        match self {
            CellValues::Float64(v) => v.len(),
            CellValues::Int64(v) => v.len(),
            CellValues::UInt8(v) => v.len(),
        }
    }
    /// Whether there are no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl From<Vec<f64>> for CellValues {
    fn from(v: Vec<f64>) -> Self {
        CellValues::Float64(v)
    }
}
impl From<Vec<i64>> for CellValues {
    fn from(v: Vec<i64>) -> Self {
        CellValues::Int64(v)
    }
}
impl From<Vec<i32>> for CellValues {
    fn from(v: Vec<i32>) -> Self {
        CellValues::Int64(v.into_iter().map(i64::from).collect())
    }
}
impl From<Vec<u32>> for CellValues {
    fn from(v: Vec<u32>) -> Self {
        CellValues::Int64(v.into_iter().map(i64::from).collect())
    }
}
impl From<Vec<usize>> for CellValues {
    fn from(v: Vec<usize>) -> Self {
        CellValues::Int64(v.into_iter().map(|x| x as i64).collect())
    }
}
impl From<Vec<bool>> for CellValues {
    fn from(v: Vec<bool>) -> Self {
        CellValues::UInt8(v.into_iter().map(u8::from).collect())
    }
}

/// Why a VTU file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// A cell array whose length is not the number of live cells.
    #[error("cell array '{name}' has {len} entries but the mesh has {cells} cells")]
    Length {
        /// The array's name.
        name: String,
        /// Its number of entries.
        len: usize,
        /// The mesh's number of live cells.
        cells: usize,
    },
    /// A cell array name that is empty, `cell_id` (reserved) or repeated.
    #[error("cell array name '{0}' is empty, reserved or used twice")]
    Name(String),
    /// The file could not be written.
    #[error("{}: {source}", file.display())]
    Io {
        /// The file.
        file: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

#[cfg(test)]
mod tests {
    use super::read::same_cycle;
    use super::*;

    #[test]
    fn base64_concatenated_encodings() {
        // "AQAAAA==" is the 4-byte header 1, "Kg==" the byte 42: two encodings.
        let b = base64::decode(b"AQAAAA==Kg==", None).unwrap();
        assert_eq!(b, vec![1, 0, 0, 0, 42]);
        let b = base64::decode(b"AQAAACo=", None).unwrap();
        assert_eq!(b, vec![1, 0, 0, 0, 42]);
        assert!(base64::decode(b"AQA", None).is_err());
        assert!(base64::decode(b"A*AA", None).is_err());
    }

    #[test]
    fn cycle_direction() {
        assert_eq!(same_cycle(&[1, 2, 3, 4], &[3, 4, 1, 2]), Some(true));
        assert_eq!(same_cycle(&[1, 2, 3, 4], &[2, 1, 4, 3]), Some(false));
        assert_eq!(same_cycle(&[1, 2, 3, 4], &[1, 3, 2, 4]), None);
        assert_eq!(same_cycle(&[1, 2, 3], &[1, 2, 3, 4]), None);
    }

    #[test]
    fn xml_errors_are_located() {
        assert!(xml::parse(b"<a><b></a>").is_err());
        assert!(xml::parse(b"<a x=1></a>").is_err());
        assert!(xml::parse(b"<a>").is_err());
        let d =
            xml::parse(b"<?xml version=\"1.0\"?><a k='v &amp; w'><!-- c --><b/>text</a>").unwrap();
        assert_eq!(d.root().attr("k"), Some("v & w"));
    }
}
