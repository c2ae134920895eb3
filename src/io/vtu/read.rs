//! The VTU reader: a file of polyhedral cells back into a validated mesh.

use super::*;
use super::{base64, xml};
use crate::io::InputError;
use crate::mesh::{validate_with, Mesh, ValidateOptions, Vec3};
use std::collections::HashMap;
use std::path::Path;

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
        if !raw.len().is_multiple_of(size) {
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
        if coords.len() / 3 != np || !coords.len().is_multiple_of(3) {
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
pub(super) fn same_cycle(a: &[usize], b: &[usize]) -> Option<bool> {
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
