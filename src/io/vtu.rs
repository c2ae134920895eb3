//! VTK XML unstructured grids (`.vtu`) with polyhedral cells, and `.pvd` collections.
//!
//! **Writing.** One `VTK_POLYHEDRON` (type 42) cell per live cell, in
//! [`Mesh::cells`] order; the points are the live vertices, renumbered densely in
//! [`Mesh::vertices`] order. A polyhedron is stored in the classic encoding that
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
//! problem is an [`InputError`] that names the file.

use super::InputError;
use crate::mesh::{validate_with, Mesh, ValidateOptions, Vec3};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

/// VTK's cell type number of a general polyhedron.
pub const VTK_POLYHEDRON: u8 = 42;

/// One column of per-cell data, one entry per live cell in [`Mesh::cells`] order.
#[derive(Clone, Debug, PartialEq)]
pub enum CellValues {
    Float64(Vec<f64>),
    Int64(Vec<i64>),
    UInt8(Vec<u8>),
}

impl CellValues {
    pub fn len(&self) -> usize {
        match self {
            CellValues::Float64(v) => v.len(),
            CellValues::Int64(v) => v.len(),
            CellValues::UInt8(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Entry `i` as a float.
    pub fn get_f64(&self, i: usize) -> Option<f64> {
        match self {
            CellValues::Float64(v) => v.get(i).copied(),
            CellValues::Int64(v) => v.get(i).map(|&x| x as f64),
            CellValues::UInt8(v) => v.get(i).map(|&x| x as f64),
        }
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
    #[error("cell array '{name}' has {len} entries but the mesh has {cells} cells")]
    Length {
        name: String,
        len: usize,
        cells: usize,
    },
    #[error("cell array name '{0}' is empty, reserved or used twice")]
    Name(String),
    #[error("{}: {source}", file.display())]
    Io {
        file: std::path::PathBuf,
        source: std::io::Error,
    },
}

fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

/// How the arrays of a written file are stored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Encoding {
    /// Text: the shortest decimal that reads back to the same `f64`.
    #[default]
    Ascii,
    /// Appended raw little-endian binary (about half the size of ASCII).
    Binary,
    /// Appended raw binary in zlib-compressed 32 KiB blocks (ParaView's default;
    /// a few times smaller than ASCII).
    Zlib,
}

/// The arrays of a file, before encoding.
enum Column<'a> {
    F64(&'a [f64]),
    I64(&'a [i64]),
    U8(&'a [u8]),
}

impl Column<'_> {
    /// Integers are stored as `Int32` when they all fit (half the bytes).
    fn narrow(v: &[i64]) -> bool {
        v.iter().all(|&x| i32::try_from(x).is_ok())
    }
    fn vtk_type(&self) -> &'static str {
        match self {
            Column::F64(_) => "Float64",
            Column::I64(v) if Self::narrow(v) => "Int32",
            Column::I64(_) => "Int64",
            Column::U8(_) => "UInt8",
        }
    }
    fn le_bytes(&self) -> Vec<u8> {
        match self {
            Column::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Column::I64(v) if Self::narrow(v) => {
                v.iter().flat_map(|&x| (x as i32).to_le_bytes()).collect()
            }
            Column::I64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Column::U8(v) => v.to_vec(),
        }
    }
    /// Numbers separated by spaces, a few per line.
    fn ascii(&self, s: &mut String, per_line: usize) {
        fn list<T: std::fmt::Debug>(s: &mut String, xs: &[T], per_line: usize) {
            for (i, x) in xs.iter().enumerate() {
                s.push_str(if i % per_line == 0 { "\n        " } else { " " });
                let _ = write!(s, "{x:?}");
            }
            s.push_str("\n      ");
        }
        match self {
            Column::F64(v) => list(s, v, per_line),
            Column::I64(v) => list(s, v, per_line),
            Column::U8(v) => list(s, v, per_line),
        }
    }
}

impl<'a> From<&'a CellValues> for Column<'a> {
    fn from(c: &'a CellValues) -> Self {
        match c {
            CellValues::Float64(v) => Column::F64(v),
            CellValues::Int64(v) => Column::I64(v),
            CellValues::UInt8(v) => Column::U8(v),
        }
    }
}

const ZLIB_BLOCK: usize = 1 << 15;

/// A binary block with a UInt64 header: `[n][data]`, or for zlib
/// `[blocks][block size][last block size][compressed sizes…][streams…]`.
fn binary_block(data: &[u8], zlib: bool) -> Vec<u8> {
    let mut out = Vec::with_capacity(data.len() / if zlib { 2 } else { 1 } + 32);
    if !zlib {
        out.extend_from_slice(&(data.len() as u64).to_le_bytes());
        out.extend_from_slice(data);
        return out;
    }
    let streams: Vec<Vec<u8>> = data
        .chunks(ZLIB_BLOCK)
        .map(|c| miniz_oxide::deflate::compress_to_vec_zlib(c, 6))
        .collect();
    for w in [streams.len(), ZLIB_BLOCK, data.len() % ZLIB_BLOCK] {
        out.extend_from_slice(&(w as u64).to_le_bytes());
    }
    for st in &streams {
        out.extend_from_slice(&(st.len() as u64).to_le_bytes());
    }
    for st in &streams {
        out.extend_from_slice(st);
    }
    out
}

/// Render a mesh and its cell data as VTU text (ASCII; see the module docs).
pub fn to_string(mesh: &Mesh, cell_data: &[(&str, CellValues)]) -> Result<String, WriteError> {
    let bytes = to_bytes(mesh, cell_data, Encoding::Ascii)?;
    // ASCII output is built from `String`s only.
    Ok(String::from_utf8(bytes).unwrap_or_default())
}

/// Render a mesh and its cell data as a VTU file in the given encoding.
pub fn to_bytes(
    mesh: &Mesh,
    cell_data: &[(&str, CellValues)],
    encoding: Encoding,
) -> Result<Vec<u8>, WriteError> {
    let nc = mesh.n_cells();
    let mut names: Vec<&str> = vec!["cell_id"];
    for (name, col) in cell_data {
        if name.is_empty() || names.contains(name) {
            return Err(WriteError::Name(name.to_string()));
        }
        names.push(name);
        if col.len() != nc {
            return Err(WriteError::Length {
                name: name.to_string(),
                len: col.len(),
                cells: nc,
            });
        }
    }
    let mut index = vec![usize::MAX; mesh.vertex_capacity()];
    for (k, v) in mesh.vertices().enumerate() {
        index[v.idx()] = k;
    }
    let points: Vec<f64> = mesh
        .vertices()
        .flat_map(|v| {
            let p = mesh.pos(v);
            [p.x, p.y, p.z]
        })
        .collect();
    let id = |v: crate::mesh::VertexId| index[v.idx()] as i64;
    let mut conn: Vec<i64> = Vec::new();
    let mut offsets: Vec<i64> = Vec::with_capacity(nc);
    let mut faces: Vec<i64> = Vec::new();
    let mut faceoffsets: Vec<i64> = Vec::with_capacity(nc);
    for c in mesh.cells() {
        conn.extend(mesh.cell_vertices(c).into_iter().map(id));
        offsets.push(conn.len() as i64);
        let cf = mesh.cell_faces(c);
        faces.push(cf.len() as i64);
        for &(f, s) in cf {
            let vs = mesh.face_vertices(f);
            faces.push(vs.len() as i64);
            match s {
                crate::mesh::Sign::Pos => faces.extend(vs.iter().map(|&v| id(v))),
                crate::mesh::Sign::Neg => faces.extend(vs.iter().rev().map(|&v| id(v))),
            }
        }
        faceoffsets.push(faces.len() as i64);
    }
    let types = vec![VTK_POLYHEDRON; nc];
    let ids: Vec<i64> = mesh.cells().map(|c| c.idx() as i64).collect();

    // (section, name, components, values per ASCII line, data)
    let mut arrays: Vec<(&str, String, usize, usize, Column)> = vec![
        ("Points", "Points".into(), 3, 3, Column::F64(&points)),
        ("Cells", "connectivity".into(), 1, 12, Column::I64(&conn)),
        ("Cells", "offsets".into(), 1, 12, Column::I64(&offsets)),
        ("Cells", "faces".into(), 1, 12, Column::I64(&faces)),
        (
            "Cells",
            "faceoffsets".into(),
            1,
            12,
            Column::I64(&faceoffsets),
        ),
        ("Cells", "types".into(), 1, 24, Column::U8(&types)),
        ("CellData", "cell_id".into(), 1, 12, Column::I64(&ids)),
    ];
    for (name, col) in cell_data {
        let per_line = if matches!(col, CellValues::Float64(_)) {
            6
        } else {
            12
        };
        arrays.push(("CellData", xml_escape(name), 1, per_line, col.into()));
    }

    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n");
    let _ = writeln!(
        s,
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\"{}>",
        if encoding == Encoding::Zlib {
            " compressor=\"vtkZLibDataCompressor\""
        } else {
            ""
        }
    );
    s.push_str("  <UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{nc}\">",
        mesh.n_vertices()
    );
    let mut appended: Vec<u8> = Vec::new();
    let mut open: Option<&str> = None;
    for (section, name, ncomp, per_line, col) in &arrays {
        if open != Some(section) {
            if let Some(o) = open {
                let _ = writeln!(s, "    </{o}>");
            }
            let _ = writeln!(s, "    <{section}>");
            open = Some(section);
        }
        let comps = if *ncomp > 1 {
            format!(" NumberOfComponents=\"{ncomp}\"")
        } else {
            String::new()
        };
        let _ = write!(
            s,
            "      <DataArray type=\"{}\" Name=\"{name}\"{comps} format=\"{}\"",
            col.vtk_type(),
            if encoding == Encoding::Ascii {
                "ascii"
            } else {
                "appended"
            }
        );
        if encoding == Encoding::Ascii {
            s.push('>');
            col.ascii(&mut s, *per_line);
            s.push_str("</DataArray>\n");
        } else {
            let _ = writeln!(s, " offset=\"{}\"/>", appended.len());
            appended.extend(binary_block(&col.le_bytes(), encoding == Encoding::Zlib));
        }
    }
    if let Some(o) = open {
        let _ = writeln!(s, "    </{o}>");
    }
    s.push_str("    </Piece>\n  </UnstructuredGrid>\n");
    let mut out = s.into_bytes();
    if encoding != Encoding::Ascii {
        out.extend_from_slice(b"  <AppendedData encoding=\"raw\">\n   _");
        out.extend_from_slice(&appended);
        out.extend_from_slice(b"\n  </AppendedData>\n");
    }
    out.extend_from_slice(b"</VTKFile>\n");
    Ok(out)
}

/// Write a mesh and its per-cell arrays to a `.vtu` file atomically (ASCII).
pub fn write(mesh: &Mesh, cell_data: &[(&str, CellValues)], path: &Path) -> Result<(), WriteError> {
    write_with(mesh, cell_data, path, Encoding::Ascii)
}

/// [`write()`] in a chosen encoding.
pub fn write_with(
    mesh: &Mesh,
    cell_data: &[(&str, CellValues)],
    path: &Path,
    encoding: Encoding,
) -> Result<(), WriteError> {
    let bytes = to_bytes(mesh, cell_data, encoding)?;
    super::write_durably(path, &bytes).map_err(|source| WriteError::Io {
        file: path.to_path_buf(),
        source,
    })
}

/// Write a ParaView collection (`snapshots.pvd`) listing `(time, file)` pairs;
/// file names are written as given (relative to the `.pvd`'s folder).
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> std::io::Result<()> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        let _ = writeln!(
            s,
            "    <DataSet timestep=\"{t:?}\" group=\"\" part=\"0\" file=\"{}\"/>",
            xml_escape(file)
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    super::write_durably(path, s.as_bytes())
}

// ===== reading ====================================================================

/// Per-cell arrays read from a file: name and values, cell `i` = `CellId(i)`.
pub type CellData = Vec<(String, CellValues)>;

/// Read a `.vtu` file of polyhedral cells and validate the tissue (all invariants).
pub fn read(path: &Path) -> Result<Mesh, InputError> {
    Ok(read_with(path, Some(ValidateOptions::default()))?.0)
}

/// Read a `.vtu` file with its single-component cell arrays; validate with the
/// given options, or not at all with `None` (the topology is still rebuilt and
/// checked for shared-face consistency).
pub fn read_with(
    path: &Path,
    validation: Option<ValidateOptions>,
) -> Result<(Mesh, CellData), InputError> {
    let bytes = std::fs::read(path).map_err(|source| InputError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    parse_with(&bytes, path, validation)
}

/// Parse VTU bytes; `path` only names the source in errors.
pub fn parse_with(
    bytes: &[u8],
    path: &Path,
    validation: Option<ValidateOptions>,
) -> Result<(Mesh, CellData), InputError> {
    let doc = xml::parse(bytes).map_err(|(at, msg)| {
        InputError::line(path, line_of(bytes, at), format!("malformed XML: {msg}"))
    })?;
    let grid = Grid::from_doc(&doc, bytes).map_err(|e| e.into_input(path, bytes))?;
    let (mesh, data) = grid.build(path)?;
    if let Some(opt) = validation {
        validate_with(&mesh, opt).map_err(|err| {
            InputError::file(
                path,
                format!("invalid tissue: {err} (cells and points numbered from 0 in file order)"),
            )
        })?;
    }
    Ok((mesh, data))
}

fn line_of(bytes: &[u8], at: usize) -> usize {
    1 + bytes[..at.min(bytes.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// An error located at a byte offset of the file (0 = no place).
struct Located {
    at: Option<usize>,
    msg: String,
}

impl Located {
    fn at(at: usize, msg: impl Into<String>) -> Self {
        Located {
            at: Some(at),
            msg: msg.into(),
        }
    }
    fn into_input(self, path: &Path, bytes: &[u8]) -> InputError {
        match self.at {
            Some(a) => InputError::line(path, line_of(bytes, a), self.msg),
            None => InputError::file(path, self.msg),
        }
    }
}

/// Decoded numbers of one data array.
enum Num {
    Int(Vec<i64>),
    Float(Vec<f64>),
}

struct Grid {
    points: Vec<Vec3>,
    /// Per cell, its face loops (point indices).
    cells: Vec<Vec<Vec<usize>>>,
    cell_data: CellData,
}

/// The scalar types of VTK XML and their sizes in bytes.
fn type_size(t: &str) -> Option<(usize, bool, bool)> {
    // (bytes, is_float, is_signed)
    Some(match t {
        "Int8" => (1, false, true),
        "UInt8" => (1, false, false),
        "Int16" => (2, false, true),
        "UInt16" => (2, false, false),
        "Int32" => (4, false, true),
        "UInt32" => (4, false, false),
        "Int64" => (8, false, true),
        "UInt64" => (8, false, false),
        "Float32" => (4, true, true),
        "Float64" => (8, true, true),
        _ => return None,
    })
}

struct Ctx<'a> {
    bytes: &'a [u8],
    little: bool,
    header64: bool,
    compressed: Option<String>,
    appended: Option<(usize, bool)>, // (start of data after '_', raw?)
}

impl Ctx<'_> {
    fn read_array(&self, el: &xml::Element, what: &str) -> Result<Num, Located> {
        let ty = el
            .attr("type")
            .ok_or_else(|| Located::at(el.at, format!("{what}: DataArray has no type")))?;
        let (size, is_float, signed) = type_size(ty)
            .ok_or_else(|| Located::at(el.at, format!("{what}: unknown data type '{ty}'")))?;
        let format = el.attr("format").unwrap_or("ascii");
        let raw: Vec<u8> = match format {
            "ascii" => {
                let text = el.text(self.bytes);
                let toks = text.split_ascii_whitespace();
                return if is_float {
                    let mut out = Vec::new();
                    for t in toks {
                        out.push(parse_float(t).ok_or_else(|| {
                            Located::at(el.at, format!("{what}: '{t}' is not a number"))
                        })?);
                    }
                    Ok(Num::Float(out))
                } else {
                    let mut out = Vec::new();
                    for t in toks {
                        out.push(t.parse::<i64>().map_err(|_| {
                            Located::at(el.at, format!("{what}: '{t}' is not an integer"))
                        })?);
                    }
                    Ok(Num::Int(out))
                };
            }
            "binary" => {
                let text = el.text(self.bytes);
                let bytes = base64::decode(text.as_bytes(), None)
                    .map_err(|m| Located::at(el.at, format!("{what}: {m}")))?;
                self.payload(&bytes, el, what)?
            }
            "appended" => {
                let Some((start, raw)) = self.appended else {
                    return Err(Located::at(
                        el.at,
                        format!("{what}: format=\"appended\" but the file has no AppendedData"),
                    ));
                };
                let off: usize = el
                    .attr("offset")
                    .and_then(|s| s.trim().parse().ok())
                    .ok_or_else(|| {
                        Located::at(
                            el.at,
                            format!("{what}: appended array without a valid offset"),
                        )
                    })?;
                let from = start
                    .checked_add(off)
                    .filter(|&p| p <= self.bytes.len())
                    .ok_or_else(|| {
                        Located::at(
                            el.at,
                            format!("{what}: offset {off} lies beyond the end of the file"),
                        )
                    })?;
                if raw {
                    self.payload(&self.bytes[from..], el, what)?
                } else {
                    // Decode the header's words first, then as many bytes as it announces.
                    let dec = |want: usize| {
                        base64::decode(&self.bytes[from..], Some(want))
                            .map_err(|m| Located::at(el.at, format!("{what}: {m}")))
                    };
                    let hs = self.header_size();
                    let mut head = dec(hs)?;
                    if self.compressed.is_some() {
                        let nb = self.word(&head, 0, el, what)?;
                        let words = nb.checked_add(3).and_then(|w| w.checked_mul(hs));
                        let words = words.ok_or_else(|| {
                            Located::at(el.at, format!("{what}: {nb} blocks is too many"))
                        })?;
                        head = dec(words)?;
                    }
                    let total = self.block_extent(&head, el, what)?;
                    self.payload(&dec(total)?, el, what)?
                }
            }
            other => {
                return Err(Located::at(
                    el.at,
                    format!("{what}: unknown format '{other}'"),
                ));
            }
        };
        if raw.len() % size != 0 {
            return Err(Located::at(
                el.at,
                format!(
                    "{what}: {} bytes is not a whole number of {ty} values",
                    raw.len()
                ),
            ));
        }
        let chunks = raw.chunks_exact(size);
        let word = |c: &[u8]| -> u64 {
            let mut b = [0u8; 8];
            if self.little {
                b[..size].copy_from_slice(c);
                u64::from_le_bytes(b)
            } else {
                b[8 - size..].copy_from_slice(c);
                u64::from_be_bytes(b)
            }
        };
        Ok(if is_float {
            Num::Float(
                chunks
                    .map(|c| {
                        let w = word(c);
                        if size == 4 {
                            f32::from_bits(w as u32) as f64
                        } else {
                            f64::from_bits(w)
                        }
                    })
                    .collect(),
            )
        } else {
            let mut out = Vec::with_capacity(raw.len() / size);
            for c in chunks {
                let w = word(c);
                let x = if signed {
                    let shift = 64 - 8 * size as u32;
                    ((w << shift) as i64) >> shift
                } else {
                    i64::try_from(w).map_err(|_| {
                        Located::at(el.at, format!("{what}: value {w} is too large"))
                    })?
                };
                out.push(x);
            }
            Num::Int(out)
        })
    }

    fn header_size(&self) -> usize {
        if self.header64 {
            8
        } else {
            4
        }
    }

    /// Header word `k` of a binary block.
    fn word(&self, b: &[u8], k: usize, el: &xml::Element, what: &str) -> Result<usize, Located> {
        let hs = self.header_size();
        let Some(c) = b.get(k * hs..(k + 1) * hs) else {
            return Err(Located::at(
                el.at,
                format!("{what}: binary block shorter than its header"),
            ));
        };
        let mut w = [0u8; 8];
        let n = if self.little {
            w[..hs].copy_from_slice(c);
            u64::from_le_bytes(w)
        } else {
            w[8 - hs..].copy_from_slice(c);
            u64::from_be_bytes(w)
        };
        usize::try_from(n).map_err(|_| Located::at(el.at, format!("{what}: size {n} too large")))
    }

    /// Total bytes of a binary block, header included, from its header. An
    /// uncompressed block is `[n][n bytes]`; a compressed one
    /// `[blocks][block size][last block size][compressed sizes…][zlib streams…]`.
    fn block_extent(&self, b: &[u8], el: &xml::Element, what: &str) -> Result<usize, Located> {
        let hs = self.header_size();
        let too_big = || Located::at(el.at, format!("{what}: block sizes overflow"));
        if self.compressed.is_none() {
            return hs
                .checked_add(self.word(b, 0, el, what)?)
                .ok_or_else(too_big);
        }
        let nb = self.word(b, 0, el, what)?;
        let mut total = nb
            .checked_add(3)
            .and_then(|w| w.checked_mul(hs))
            .ok_or_else(too_big)?;
        for k in 0..nb {
            total = total
                .checked_add(self.word(b, 3 + k, el, what)?)
                .ok_or_else(too_big)?;
        }
        Ok(total)
    }

    /// The data bytes of a binary block (decompressed if the file says so).
    fn payload(&self, b: &[u8], el: &xml::Element, what: &str) -> Result<Vec<u8>, Located> {
        let hs = self.header_size();
        let end = self.block_extent(b, el, what)?;
        if end > b.len() {
            return Err(Located::at(
                el.at,
                format!("{what}: block announces {end} bytes but the data is shorter"),
            ));
        }
        let Some(c) = &self.compressed else {
            return Ok(b[hs..end].to_vec());
        };
        if c != "vtkZLibDataCompressor" {
            return Err(Located::at(
                el.at,
                format!("{what}: compressor {c} is not supported (zlib is, or save uncompressed)"),
            ));
        }
        let nb = self.word(b, 0, el, what)?;
        let bs = self.word(b, 1, el, what)?;
        let last = self.word(b, 2, el, what)?;
        let mut out = Vec::new();
        let mut at = (3 + nb) * hs;
        for k in 0..nb {
            let cs = self.word(b, 3 + k, el, what)?;
            let want = if k + 1 == nb && last != 0 { last } else { bs };
            let block =
                miniz_oxide::inflate::decompress_to_vec_zlib_with_limit(&b[at..at + cs], want)
                    .map_err(|e| {
                        Located::at(el.at, format!("{what}: zlib block {k}: {:?}", e.status))
                    })?;
            if block.len() != want {
                return Err(Located::at(
                    el.at,
                    format!(
                        "{what}: zlib block {k} holds {} bytes, {want} announced",
                        block.len()
                    ),
                ));
            }
            out.extend_from_slice(&block);
            at += cs;
        }
        Ok(out)
    }

    fn ints(&self, el: &xml::Element, what: &str) -> Result<Vec<i64>, Located> {
        match self.read_array(el, what)? {
            Num::Int(v) => Ok(v),
            Num::Float(_) => Err(Located::at(
                el.at,
                format!("{what} must have an integer type"),
            )),
        }
    }
}

fn parse_float(t: &str) -> Option<f64> {
    t.parse::<f64>()
        .ok()
        .or_else(|| match t.to_ascii_lowercase().as_str() {
            "nan" | "-nan" => Some(f64::NAN),
            "inf" | "infinity" => Some(f64::INFINITY),
            "-inf" | "-infinity" => Some(f64::NEG_INFINITY),
            _ => None,
        })
}

fn count_attr(el: &xml::Element, name: &str) -> Result<usize, Located> {
    let s = el
        .attr(name)
        .ok_or_else(|| Located::at(el.at, format!("<{}> has no {name}", el.name)))?;
    s.trim()
        .parse()
        .map_err(|_| Located::at(el.at, format!("{name}=\"{s}\" is not a count")))
}

/// Split `data` by end offsets: item `i` is `data[ends[i-1]..ends[i]]`.
fn split_by_ends<'a>(
    data: &'a [i64],
    ends: &[i64],
    el: &xml::Element,
    what: &str,
) -> Result<Vec<&'a [i64]>, Located> {
    let mut out = Vec::with_capacity(ends.len());
    let mut prev = 0usize;
    for (i, &e) in ends.iter().enumerate() {
        let e = usize::try_from(e)
            .ok()
            .filter(|&e| e >= prev && e <= data.len())
            .ok_or_else(|| {
                Located::at(
                    el.at,
                    format!("{what}: offset {e} of item {i} is out of order or beyond the data"),
                )
            })?;
        out.push(&data[prev..e]);
        prev = e;
    }
    Ok(out)
}

impl Grid {
    fn from_doc(doc: &xml::Doc, bytes: &[u8]) -> Result<Grid, Located> {
        let root = doc.root();
        if root.name != "VTKFile" {
            return Err(Located::at(
                root.at,
                format!("root element is <{}>, not <VTKFile>", root.name),
            ));
        }
        if root.attr("type") != Some("UnstructuredGrid") {
            return Err(Located::at(
                root.at,
                format!(
                    "VTKFile type is '{}', not 'UnstructuredGrid'",
                    root.attr("type").unwrap_or("")
                ),
            ));
        }
        let little = match root.attr("byte_order").unwrap_or("LittleEndian") {
            "LittleEndian" => true,
            "BigEndian" => false,
            o => return Err(Located::at(root.at, format!("unknown byte_order '{o}'"))),
        };
        let header64 = match root.attr("header_type").unwrap_or("UInt32") {
            "UInt32" => false,
            "UInt64" => true,
            o => {
                return Err(Located::at(
                    root.at,
                    format!("unsupported header_type '{o}'"),
                ))
            }
        };
        let appended = doc.child(root, "AppendedData").map(|a| {
            let raw = a.attr("encoding").unwrap_or("raw") == "raw";
            (a.data_start, raw)
        });
        let ctx = Ctx {
            bytes,
            little,
            header64,
            compressed: root.attr("compressor").map(str::to_string),
            appended,
        };
        let grid = doc
            .child(root, "UnstructuredGrid")
            .ok_or_else(|| Located::at(root.at, "no <UnstructuredGrid> element"))?;
        let pieces: Vec<&xml::Element> = doc.children(grid, "Piece").collect();
        let piece = match pieces.as_slice() {
            [p] => *p,
            [] => return Err(Located::at(grid.at, "no <Piece> element")),
            _ => {
                return Err(Located::at(
                    pieces[1].at,
                    "more than one <Piece> (not supported)",
                ))
            }
        };
        let np = count_attr(piece, "NumberOfPoints")?;
        let nc = count_attr(piece, "NumberOfCells")?;
        if nc == 0 {
            return Err(Located::at(piece.at, "the grid has no cells"));
        }
        let pts_el = doc
            .child(piece, "Points")
            .and_then(|p| doc.child(p, "DataArray"))
            .ok_or_else(|| Located::at(piece.at, "no <Points><DataArray>"))?;
        if pts_el.attr("NumberOfComponents").unwrap_or("1").trim() != "3" {
            return Err(Located::at(
                pts_el.at,
                "Points must have NumberOfComponents=\"3\"",
            ));
        }
        let coords: Vec<f64> = match ctx.read_array(pts_el, "Points")? {
            Num::Float(v) => v,
            Num::Int(v) => v.into_iter().map(|x| x as f64).collect(),
        };
        if coords.len() / 3 != np || coords.len() % 3 != 0 {
            return Err(Located::at(
                pts_el.at,
                format!(
                    "Points has {} numbers, but NumberOfPoints=\"{np}\" needs three per point",
                    coords.len()
                ),
            ));
        }
        let mut points = Vec::with_capacity(np);
        for (i, c) in coords.chunks_exact(3).enumerate() {
            if !c.iter().all(|x| x.is_finite()) {
                return Err(Located::at(
                    pts_el.at,
                    format!("point {i} has a non-finite coordinate"),
                ));
            }
            points.push(Vec3::new(c[0], c[1], c[2]));
        }

        let cells_el = doc
            .child(piece, "Cells")
            .ok_or_else(|| Located::at(piece.at, "no <Cells> element"))?;
        let arr = |name: &str| {
            doc.children(cells_el, "DataArray")
                .find(|e| e.attr("Name") == Some(name))
        };
        let types_el = arr("types").ok_or_else(|| Located::at(cells_el.at, "no 'types' array"))?;
        let types = ctx.ints(types_el, "types")?;
        if types.len() != nc {
            return Err(Located::at(
                types_el.at,
                format!(
                    "'types' has {} entries for NumberOfCells=\"{nc}\"",
                    types.len()
                ),
            ));
        }
        if let Some(i) = types.iter().position(|&t| t != VTK_POLYHEDRON as i64) {
            return Err(Located::at(
                types_el.at,
                format!(
                    "cell {i} has VTK type {} (only polyhedra, type {VTK_POLYHEDRON}, are supported)",
                    types[i]
                ),
            ));
        }

        let mut cells: Vec<Vec<Vec<usize>>> = Vec::with_capacity(nc);
        let check_loop =
            |l: &[i64], el: &xml::Element, cell: usize| -> Result<Vec<usize>, Located> {
                let mut out = Vec::with_capacity(l.len());
                for &p in l {
                    let p = usize::try_from(p).ok().filter(|&p| p < np).ok_or_else(|| {
                        Located::at(
                            el.at,
                            format!("cell {cell}: point index {p} out of range 0..{np}"),
                        )
                    })?;
                    out.push(p);
                }
                Ok(out)
            };
        if let Some(faces_el) = arr("faces") {
            let faces = ctx.ints(faces_el, "faces")?;
            let fo_el = arr("faceoffsets")
                .ok_or_else(|| Located::at(cells_el.at, "a 'faces' array without 'faceoffsets'"))?;
            let fo = ctx.ints(fo_el, "faceoffsets")?;
            if fo.len() != nc {
                return Err(Located::at(
                    fo_el.at,
                    format!("'faceoffsets' has {} entries for {nc} cells", fo.len()),
                ));
            }
            let streams = split_by_ends(&faces, &fo, fo_el, "faceoffsets")?;
            for (i, st) in streams.into_iter().enumerate() {
                let bad = |m: String| Located::at(faces_el.at, format!("cell {i}: {m}"));
                let Some((&nf, mut rest)) = st.split_first() else {
                    return Err(bad("empty face stream".into()));
                };
                let mut loops = Vec::new();
                for k in 0..nf.max(0) {
                    let Some((&n, tail)) = rest.split_first() else {
                        return Err(bad(format!("face stream ends in face {k} of {nf}")));
                    };
                    let n = usize::try_from(n)
                        .ok()
                        .filter(|&n| n <= tail.len())
                        .ok_or_else(|| bad(format!("face {k} has a bad point count {n}")))?;
                    loops.push(check_loop(&tail[..n], faces_el, i)?);
                    rest = &tail[n..];
                }
                if !rest.is_empty() || nf < 0 {
                    return Err(bad(format!(
                        "face stream holds {} numbers beyond its {nf} faces",
                        rest.len()
                    )));
                }
                cells.push(loops);
            }
        } else if let Some(fc_el) = arr("face_connectivity") {
            let need = |name: &str| {
                arr(name).ok_or_else(|| {
                    Located::at(cells_el.at, format!("'face_connectivity' without '{name}'"))
                })
            };
            let fo_el = need("face_offsets")?;
            let pf_el = need("polyhedron_to_faces")?;
            let po_el = need("polyhedron_offsets")?;
            let fc = ctx.ints(fc_el, "face_connectivity")?;
            let fo = ctx.ints(fo_el, "face_offsets")?;
            let pf = ctx.ints(pf_el, "polyhedron_to_faces")?;
            let po = ctx.ints(po_el, "polyhedron_offsets")?;
            if po.len() != nc {
                return Err(Located::at(
                    po_el.at,
                    format!(
                        "'polyhedron_offsets' has {} entries for {nc} cells",
                        po.len()
                    ),
                ));
            }
            let face_loops = split_by_ends(&fc, &fo, fo_el, "face_offsets")?;
            for (i, fs) in split_by_ends(&pf, &po, po_el, "polyhedron_offsets")?
                .into_iter()
                .enumerate()
            {
                let mut loops = Vec::with_capacity(fs.len());
                for &f in fs {
                    let l = usize::try_from(f)
                        .ok()
                        .and_then(|f| face_loops.get(f))
                        .ok_or_else(|| {
                            Located::at(pf_el.at, format!("cell {i}: face index {f} out of range"))
                        })?;
                    loops.push(check_loop(l, fc_el, i)?);
                }
                cells.push(loops);
            }
        } else {
            return Err(Located::at(
                cells_el.at,
                "no polyhedron face arrays ('faces'/'faceoffsets' or 'face_connectivity'/...)",
            ));
        }

        let mut cell_data = Vec::new();
        if let Some(cd) = doc.child(piece, "CellData") {
            for el in doc.children(cd, "DataArray") {
                let Some(name) = el.attr("Name") else {
                    continue;
                };
                if el.attr("NumberOfComponents").unwrap_or("1").trim() != "1" {
                    continue;
                }
                let what = format!("cell array '{name}'");
                let vals = match ctx.read_array(el, &what)? {
                    Num::Float(v) => CellValues::Float64(v),
                    Num::Int(v) if el.attr("type") == Some("UInt8") => {
                        CellValues::UInt8(v.into_iter().map(|x| x as u8).collect())
                    }
                    Num::Int(v) => CellValues::Int64(v),
                };
                if vals.len() != nc {
                    return Err(Located::at(
                        el.at,
                        format!("{what} has {} entries for {nc} cells", vals.len()),
                    ));
                }
                cell_data.push((name.to_string(), vals));
            }
        }
        Ok(Grid {
            points,
            cells,
            cell_data,
        })
    }

    /// Rebuild the shared topology from the cells' face loops.
    fn build(self, path: &Path) -> Result<(Mesh, CellData), InputError> {
        let err = |m: String| InputError::file(path, m);
        // Dense renumbering of the points some cell uses, in file order.
        let mut used = vec![false; self.points.len()];
        for l in self.cells.iter().flatten() {
            for &p in l {
                used[p] = true;
            }
        }
        let mut new_index = vec![usize::MAX; self.points.len()];
        let mut positions = Vec::new();
        for (i, p) in self.points.iter().enumerate() {
            if used[i] {
                new_index[i] = positions.len();
                positions.push(*p);
            }
        }
        type Poly = (Vec<usize>, usize, Option<usize>);
        let mut polys: Vec<Poly> = Vec::new();
        // Lookup only (never iterated): sorted vertex set → polygon index.
        let mut by_set: HashMap<Vec<usize>, usize> = HashMap::new();
        for (c, loops) in self.cells.iter().enumerate() {
            if loops.len() < 4 {
                return Err(err(format!(
                    "cell {c} has {} faces (at least 4 needed)",
                    loops.len()
                )));
            }
            for (k, l) in loops.iter().enumerate() {
                let l: Vec<usize> = l.iter().map(|&p| new_index[p]).collect();
                if l.len() < 3 {
                    return Err(err(format!(
                        "cell {c}, face {k} has {} points (at least 3 needed)",
                        l.len()
                    )));
                }
                let mut key = l.clone();
                key.sort_unstable();
                if key.windows(2).any(|w| w[0] == w[1]) {
                    return Err(err(format!(
                        "cell {c}, face {k} passes through a point twice"
                    )));
                }
                match by_set.get(&key) {
                    None => {
                        by_set.insert(key, polys.len());
                        polys.push((l, c, None));
                    }
                    Some(&j) => {
                        let (first, inner, outer) = &mut polys[j];
                        if *inner == c {
                            return Err(err(format!("cell {c} lists the same face twice")));
                        }
                        if let Some(o) = outer {
                            return Err(err(format!(
                                "a face of cell {c} is also a face of cells {inner} and {o} (at most two cells share a face)"
                            )));
                        }
                        match same_cycle(first, &l) {
                            Some(false) => *outer = Some(c),
                            Some(true) => {
                                return Err(err(format!(
                                    "cells {inner} and {c} list their shared face in the same direction \
                                     (each cell's face loops must run anticlockwise seen from outside)"
                                )))
                            }
                            None => {
                                return Err(err(format!(
                                    "cells {inner} and {c} list a face on the same points in different orders"
                                )))
                            }
                        }
                    }
                }
            }
        }
        let mesh = Mesh::from_polygons(positions, &polys, self.cells.len())
            .map_err(|e| err(format!("cannot build the tissue: {e}")))?;
        Ok((mesh, self.cell_data))
    }
}

/// Whether `b` is the cycle `a` (`Some(true)`), `a` reversed (`Some(false)`), or neither.
fn same_cycle(a: &[usize], b: &[usize]) -> Option<bool> {
    let n = a.len();
    if b.len() != n {
        return None;
    }
    let s = b.iter().position(|&x| x == a[0])?;
    if (0..n).all(|k| b[(s + k) % n] == a[k]) {
        Some(true)
    } else if (0..n).all(|k| b[(s + n - k) % n] == a[k]) {
        Some(false)
    } else {
        None
    }
}

/// Base64 as VTK writes it: possibly several padded encodings one after another.
mod base64 {
    fn val(c: u8) -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => (c - b'A') as u32,
            b'a'..=b'z' => (c - b'a') as u32 + 26,
            b'0'..=b'9' => (c - b'0') as u32 + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        })
    }

    /// Decode whitespace-separated base64, restarting after each padded group;
    /// stop once `want` bytes are decoded (or at the first `<` / end of input).
    pub fn decode(s: &[u8], want: Option<usize>) -> Result<Vec<u8>, String> {
        let mut out = Vec::new();
        let mut group = [0u8; 4];
        let mut n = 0usize;
        for &c in s {
            if want.is_some_and(|w| out.len() >= w) {
                break;
            }
            if c.is_ascii_whitespace() {
                continue;
            }
            if c == b'<' {
                break;
            }
            group[n] = c;
            n += 1;
            if n == 4 {
                n = 0;
                let pad = group.iter().rev().take_while(|&&x| x == b'=').count();
                if pad > 2 || group[..4 - pad].contains(&b'=') {
                    return Err("invalid base64 padding".into());
                }
                let mut acc = 0u32;
                for &g in &group[..4 - pad] {
                    acc = (acc << 6)
                        | val(g)
                            .ok_or_else(|| format!("invalid base64 character '{}'", g as char))?;
                }
                acc <<= 6 * pad as u32;
                let b = acc.to_be_bytes();
                out.extend_from_slice(&b[1..4 - pad]);
            }
        }
        if n != 0 && want.is_none_or(|w| out.len() < w) {
            return Err("base64 data ends inside a group".into());
        }
        if let Some(w) = want {
            if out.len() < w {
                return Err(format!("base64 data holds {} bytes, {w} needed", out.len()));
            }
            out.truncate(w);
        }
        Ok(out)
    }
}

/// A small non-validating XML reader: elements, attributes and direct text,
/// enough for VTK files. `<AppendedData>` ends the parse: what follows its `_`
/// marker is raw bytes, addressed by offsets.
mod xml {
    pub struct Element {
        pub name: String,
        attrs: Vec<(String, String)>,
        /// Byte ranges of this element's own text (not its children's).
        text: Vec<(usize, usize)>,
        children: Vec<usize>,
        /// Byte offset of the start tag.
        pub at: usize,
        /// For `<AppendedData>`: the byte after the `_` marker.
        pub data_start: usize,
    }

    impl Element {
        pub fn attr(&self, name: &str) -> Option<&str> {
            self.attrs
                .iter()
                .find(|(k, _)| k == name)
                .map(|(_, v)| v.as_str())
        }
        pub fn text<'a>(&self, bytes: &'a [u8]) -> std::borrow::Cow<'a, str> {
            match self.text.as_slice() {
                [(a, b)] => String::from_utf8_lossy(&bytes[*a..*b]),
                rs => {
                    let mut s = String::new();
                    for &(a, b) in rs {
                        s.push_str(&String::from_utf8_lossy(&bytes[a..b]));
                        s.push(' ');
                    }
                    std::borrow::Cow::Owned(s)
                }
            }
        }
    }

    pub struct Doc {
        els: Vec<Element>,
    }

    impl Doc {
        pub fn root(&self) -> &Element {
            &self.els[0]
        }
        pub fn children<'a>(
            &'a self,
            el: &'a Element,
            name: &'a str,
        ) -> impl Iterator<Item = &'a Element> + 'a {
            el.children
                .iter()
                .map(|&i| &self.els[i])
                .filter(move |e| e.name == name)
        }
        pub fn child<'a>(&'a self, el: &'a Element, name: &'a str) -> Option<&'a Element> {
            self.children(el, name).next()
        }
    }

    fn find(b: &[u8], from: usize, pat: &[u8]) -> Option<usize> {
        b.get(from..)?
            .windows(pat.len())
            .position(|w| w == pat)
            .map(|p| p + from)
    }

    fn unescape(s: &str) -> String {
        if !s.contains('&') {
            return s.to_string();
        }
        s.replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&quot;", "\"")
            .replace("&apos;", "'")
            .replace("&amp;", "&")
    }

    fn is_name(c: u8) -> bool {
        c.is_ascii_alphanumeric() || matches!(c, b'_' | b'-' | b'.' | b':')
    }

    /// Parse a document; errors carry the byte offset where they were found.
    pub fn parse(b: &[u8]) -> Result<Doc, (usize, String)> {
        let mut els: Vec<Element> = Vec::new();
        let mut stack: Vec<usize> = Vec::new();
        let mut i = 0usize;
        let mut done = false;
        while i < b.len() && !done {
            if b[i] != b'<' {
                let end = b[i..]
                    .iter()
                    .position(|&c| c == b'<')
                    .map_or(b.len(), |p| p + i);
                if let Some(&top) = stack.last() {
                    els[top].text.push((i, end));
                } else if !b[i..end].iter().all(|c| c.is_ascii_whitespace()) {
                    return Err((i, "text outside the root element".into()));
                }
                i = end;
                continue;
            }
            let rest = &b[i..];
            if rest.starts_with(b"<?") {
                i = find(b, i, b"?>").ok_or((i, "unterminated <?".to_string()))? + 2;
            } else if rest.starts_with(b"<!--") {
                i = find(b, i, b"-->").ok_or((i, "unterminated comment".to_string()))? + 3;
            } else if rest.starts_with(b"<![CDATA[") {
                let end = find(b, i, b"]]>").ok_or((i, "unterminated CDATA".to_string()))?;
                if let Some(&top) = stack.last() {
                    els[top].text.push((i + 9, end));
                }
                i = end + 3;
            } else if rest.starts_with(b"<!") {
                i = find(b, i, b">").ok_or((i, "unterminated <!".to_string()))? + 1;
            } else if rest.starts_with(b"</") {
                let mut j = i + 2;
                while j < b.len() && is_name(b[j]) {
                    j += 1;
                }
                let name = String::from_utf8_lossy(&b[i + 2..j]).into_owned();
                let Some(top) = stack.pop() else {
                    return Err((i, format!("closing tag </{name}> without an open element")));
                };
                if els[top].name != name {
                    return Err((
                        i,
                        format!("closing tag </{name}> does not match <{}>", els[top].name),
                    ));
                }
                i = find(b, j, b">").ok_or((i, "unterminated closing tag".to_string()))? + 1;
                if stack.is_empty() {
                    done = true;
                }
            } else {
                let start = i;
                let mut j = i + 1;
                while j < b.len() && is_name(b[j]) {
                    j += 1;
                }
                if j == i + 1 {
                    return Err((i, "'<' not followed by a tag name".into()));
                }
                let name = String::from_utf8_lossy(&b[i + 1..j]).into_owned();
                let mut attrs = Vec::new();
                let self_closing;
                loop {
                    while j < b.len() && b[j].is_ascii_whitespace() {
                        j += 1;
                    }
                    match b.get(j) {
                        None => return Err((start, format!("unterminated tag <{name}>"))),
                        Some(b'>') => {
                            self_closing = false;
                            j += 1;
                            break;
                        }
                        Some(b'/') if b.get(j + 1) == Some(&b'>') => {
                            self_closing = true;
                            j += 2;
                            break;
                        }
                        Some(_) => {}
                    }
                    let k0 = j;
                    while j < b.len() && is_name(b[j]) {
                        j += 1;
                    }
                    if j == k0 {
                        return Err((j, format!("bad attribute in <{name}>")));
                    }
                    let key = String::from_utf8_lossy(&b[k0..j]).into_owned();
                    while j < b.len() && b[j].is_ascii_whitespace() {
                        j += 1;
                    }
                    if b.get(j) != Some(&b'=') {
                        return Err((j, format!("attribute {key} of <{name}> has no value")));
                    }
                    j += 1;
                    while j < b.len() && b[j].is_ascii_whitespace() {
                        j += 1;
                    }
                    let q = match b.get(j) {
                        Some(&q @ (b'"' | b'\'')) => q,
                        _ => return Err((j, format!("attribute {key} of <{name}> is not quoted"))),
                    };
                    let v0 = j + 1;
                    let v1 = b[v0..]
                        .iter()
                        .position(|&c| c == q)
                        .map(|p| p + v0)
                        .ok_or((j, format!("unterminated value of attribute {key}")))?;
                    attrs.push((key, unescape(&String::from_utf8_lossy(&b[v0..v1]))));
                    j = v1 + 1;
                }
                let idx = els.len();
                let mut el = Element {
                    name,
                    attrs,
                    text: Vec::new(),
                    children: Vec::new(),
                    at: start,
                    data_start: 0,
                };
                match stack.last() {
                    Some(&top) => els[top].children.push(idx),
                    None if idx > 0 => return Err((start, "a second root element".into())),
                    None => {}
                }
                i = j;
                if el.name == "AppendedData" && !self_closing {
                    // Raw bytes follow the first '_': stop parsing here.
                    let us = b[i..]
                        .iter()
                        .position(|&c| c == b'_')
                        .ok_or((start, "AppendedData without its '_' marker".to_string()))?;
                    el.data_start = i + us + 1;
                    els.push(el);
                    done = true;
                    continue;
                }
                els.push(el);
                if !self_closing {
                    stack.push(idx);
                } else if stack.is_empty() {
                    done = true;
                }
            }
        }
        if els.is_empty() {
            return Err((0, "no root element".into()));
        }
        if !stack.is_empty() && !els.iter().any(|e| e.name == "AppendedData") {
            let top = *stack.last().unwrap_or(&0);
            return Err((els[top].at, format!("<{}> is never closed", els[top].name)));
        }
        Ok(Doc { els })
    }
}

#[cfg(test)]
mod tests {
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
