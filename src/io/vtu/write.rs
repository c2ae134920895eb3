//! The VTU writer: ASCII, appended binary or zlib-compressed blocks, and the
//! `.pvd` collection.

use super::*;
use crate::mesh::Mesh;
use std::fmt::Write as _;
use std::path::Path;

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
    crate::io::write_durably(path, &bytes).map_err(|source| WriteError::Io {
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
    crate::io::write_durably(path, s.as_bytes())
}

// ===== reading ====================================================================
