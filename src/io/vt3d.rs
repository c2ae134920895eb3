//! The `.vt3d` text format of the original Python code (docs/outputs.md).
//!
//! Blank-line-separated blocks, numbers separated by tabs or spaces:
//! `Nv Ne Np Nc`; the box size; `Nv` lines `x y z`; `Ne` lines `tail head`
//! (1-based vertex indices); `Np` lines `n ±k1 … ±kn` (1-based edges signed by
//! `σ`); `Nc` lines `n ±f1 … ±fn` (1-based faces signed by `Σ`, `+` when the
//! face's right-hand normal points out of the cell).

use super::InputError;
use crate::mesh::{validate, EdgeId, Entity, FaceId, Mesh, MeshError, Sign, Vec3, VertexId};
use std::fmt::Write as _;
use std::path::Path;

/// Read a `.vt3d` file and validate the tissue it describes.
pub fn read(path: &Path) -> Result<Mesh, InputError> {
    let text = std::fs::read_to_string(path).map_err(|source| InputError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    parse(&text, path)
}

struct Line<'a> {
    no: usize,
    fields: Vec<&'a str>,
}

fn int(path: &Path, l: &Line, s: &str) -> Result<i64, InputError> {
    s.parse::<i64>()
        .map_err(|_| InputError::line(path, l.no, format!("'{s}' is not an integer")))
}

fn real(path: &Path, l: &Line, s: &str) -> Result<f64, InputError> {
    let x = s
        .parse::<f64>()
        .map_err(|_| InputError::line(path, l.no, format!("'{s}' is not a number")))?;
    if !x.is_finite() {
        return Err(InputError::line(path, l.no, format!("'{s}' is not finite")));
    }
    Ok(x)
}

/// Parse `.vt3d` text; `path` only names the source in errors.
pub fn parse(text: &str, path: &Path) -> Result<Mesh, InputError> {
    // Split into blocks of non-blank lines.
    let mut blocks: Vec<Vec<Line>> = Vec::new();
    let mut cur: Vec<Line> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let fields: Vec<&str> = raw.split_whitespace().collect();
        if fields.is_empty() {
            if !cur.is_empty() {
                blocks.push(std::mem::take(&mut cur));
            }
        } else {
            cur.push(Line { no: i + 1, fields });
        }
    }
    if !cur.is_empty() {
        blocks.push(cur);
    }
    let last_line = text.lines().count().max(1);
    let Some(head) = blocks.first() else {
        return Err(InputError::file(
            path,
            "empty file (expected the counts Nv Ne Np Nc)",
        ));
    };
    let h = &head[0];
    if head.len() != 1 || h.fields.len() != 4 {
        return Err(InputError::line(
            path,
            h.no,
            "expected one line 'Nv Ne Np Nc'",
        ));
    }
    let mut counts = [0usize; 4];
    for (k, s) in h.fields.iter().enumerate() {
        let n = int(path, h, s)?;
        if n <= 0 {
            return Err(InputError::line(
                path,
                h.no,
                format!("count '{s}' must be positive"),
            ));
        }
        // Each element needs at least one line of text: a count beyond the
        // file's length is wrong, whatever the content.
        if n as usize > last_line {
            return Err(InputError::line(
                path,
                h.no,
                format!("count {n} exceeds the number of lines in the file"),
            ));
        }
        counts[k] = n as usize;
    }
    let [nv, ne, np, nc] = counts;
    let names = ["box size", "vertex", "edge", "face", "cell"];
    let expect = [1, nv, ne, np, nc];
    if blocks.len() < 6 {
        let at = blocks
            .last()
            .and_then(|b| b.last())
            .map(|l| l.no)
            .unwrap_or(1);
        return Err(InputError::line(
            path,
            at,
            format!(
                "file ends early: {} of 6 blocks found (missing the {} block)",
                blocks.len(),
                names[blocks.len() - 1]
            ),
        ));
    }
    if blocks.len() > 6 {
        return Err(InputError::line(
            path,
            blocks[6][0].no,
            "unexpected text after the cell block",
        ));
    }
    for k in 0..5 {
        let b = &blocks[k + 1];
        if b.len() != expect[k] {
            return Err(InputError::line(
                path,
                b[0].no,
                format!(
                    "the {} block has {} lines, but the header says {}",
                    names[k],
                    b.len(),
                    expect[k]
                ),
            ));
        }
    }
    let mut m = Mesh::new();
    for l in &blocks[2] {
        if l.fields.len() != 3 {
            return Err(InputError::line(path, l.no, "expected 'x y z'"));
        }
        let p = Vec3::new(
            real(path, l, l.fields[0])?,
            real(path, l, l.fields[1])?,
            real(path, l, l.fields[2])?,
        );
        m.add_vertex(p);
    }
    let index = |l: &Line, s: &str, n: usize, what: &str| -> Result<(usize, Sign), InputError> {
        let k = int(path, l, s)?;
        if k == 0 || k.unsigned_abs() as usize > n {
            return Err(InputError::line(
                path,
                l.no,
                format!("{what} index {k} out of range 1..={n} (or its negative)"),
            ));
        }
        Ok((k.unsigned_abs() as usize - 1, Sign::from_bool(k > 0)))
    };
    for l in &blocks[3] {
        if l.fields.len() != 2 {
            return Err(InputError::line(path, l.no, "expected 'tail head'"));
        }
        let (t, st) = index(l, l.fields[0], nv, "vertex")?;
        let (h, sh) = index(l, l.fields[1], nv, "vertex")?;
        if st == Sign::Neg || sh == Sign::Neg {
            return Err(InputError::line(
                path,
                l.no,
                "vertex indices must be positive",
            ));
        }
        if t == h {
            return Err(InputError::line(
                path,
                l.no,
                "edge joins a vertex to itself",
            ));
        }
        m.add_edge(VertexId::from_idx(t), VertexId::from_idx(h));
    }
    let signed_list = |l: &Line, n: usize, what: &str| -> Result<Vec<(usize, Sign)>, InputError> {
        let k = int(path, l, l.fields[0])?;
        if k < 1 || k as usize + 1 != l.fields.len() {
            return Err(InputError::line(
                path,
                l.no,
                format!("the line says {k} {what}s but lists {}", l.fields.len() - 1),
            ));
        }
        l.fields[1..].iter().map(|s| index(l, s, n, what)).collect()
    };
    for l in &blocks[4] {
        let list = signed_list(l, ne, "edge")?;
        if list.len() < 3 {
            return Err(InputError::line(
                path,
                l.no,
                "a face needs at least 3 edges",
            ));
        }
        let loop_ = order_loop(&m, &list).map_err(|msg| InputError::line(path, l.no, msg))?;
        m.add_face(loop_);
    }
    for l in &blocks[5] {
        let list = signed_list(l, np, "face")?;
        let mut faces: Vec<(FaceId, Sign)> = Vec::with_capacity(list.len());
        for (k, s) in list {
            let f = FaceId::from_idx(k);
            if faces.iter().any(|(g, _)| *g == f) {
                return Err(InputError::line(
                    path,
                    l.no,
                    format!("face {} listed twice", k + 1),
                ));
            }
            if m.face_cells(f).len() >= 2 {
                return Err(InputError::line(
                    path,
                    l.no,
                    format!("face {} already bounds two cells", k + 1),
                ));
            }
            faces.push((f, s));
        }
        m.add_cell(faces);
    }
    let line_of = |e: &Entity| -> usize {
        match e {
            Entity::Vertex(v) => blocks[2][v.idx()].no,
            Entity::Edge(x) => blocks[3][x.idx()].no,
            Entity::Face(f) => blocks[4][f.idx()].no,
            Entity::Cell(c) => blocks[5][c.idx()].no,
        }
    };
    for f in m.faces() {
        if m.face_cells(f).is_empty() {
            return Err(InputError::line(
                path,
                blocks[4][f.idx()].no,
                format!("face {} belongs to no cell", f.0 + 1),
            ));
        }
    }
    validate(&m).map_err(|err| match &err {
        MeshError::Violation { entity, .. } => InputError::line(
            path,
            line_of(entity),
            format!("invalid tissue: {err} (1-based: add 1)"),
        ),
        MeshError::Invalid(_) => InputError::file(path, format!("invalid tissue: {err}")),
    })?;
    Ok(m)
}

/// Put a face's signed edges into loop order. Files from the original code list
/// a face's edges with their orientation but not always in order around the
/// face: the loop is rebuilt by chaining each oriented edge's end to the next
/// one's start, beginning with the first edge listed.
fn order_loop(m: &Mesh, list: &[(usize, Sign)]) -> Result<Vec<(EdgeId, Sign)>, String> {
    let items: Vec<(EdgeId, Sign)> = list
        .iter()
        .map(|&(k, s)| (EdgeId::from_idx(k), s))
        .collect();
    let n = items.len();
    for i in 0..n {
        for j in i + 1..n {
            if items[i].0 == items[j].0 {
                return Err(format!(
                    "edge {} appears twice in the face",
                    items[i].0 .0 + 1
                ));
            }
            if m.edge(items[i].0).start(items[i].1) == m.edge(items[j].0).start(items[j].1) {
                return Err(format!(
                    "edges {} and {} both leave vertex {}: not one oriented loop",
                    items[i].0 .0 + 1,
                    items[j].0 .0 + 1,
                    m.edge(items[i].0).start(items[i].1).0 + 1
                ));
            }
        }
    }
    let mut out = Vec::with_capacity(n);
    let mut used = vec![false; n];
    let mut cur = 0usize;
    for _ in 0..n {
        used[cur] = true;
        out.push(items[cur]);
        let end = m.edge(items[cur].0).end(items[cur].1);
        match (0..n).find(|&j| !used[j] && m.edge(items[j].0).start(items[j].1) == end) {
            Some(j) => cur = j,
            None => break,
        }
    }
    let closes =
        m.edge(out[out.len() - 1].0).end(out[out.len() - 1].1) == m.edge(out[0].0).start(out[0].1);
    if out.len() != n || !closes {
        return Err("the signed edges do not form one closed oriented loop".into());
    }
    Ok(out)
}

/// Render a mesh as `.vt3d` text (elements renumbered densely, 1-based).
pub fn to_string(m: &Mesh) -> String {
    let (m, _) = m.compact();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}\t{}\t{}\t{}\t\n",
        m.n_vertices(),
        m.n_edges(),
        m.n_faces(),
        m.n_cells()
    );
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for v in m.vertices() {
        lo = lo.inf(&m.pos(v));
        hi = hi.sup(&m.pos(v));
    }
    let size = (hi - lo).map(|x| if x.is_finite() { x.ceil() } else { 0.0 });
    let _ = writeln!(s, "{}\t{}\t{}\t\n", size.x, size.y, size.z);
    for v in m.vertices() {
        let p = m.pos(v);
        let _ = writeln!(s, "{:?}\t{:?}\t{:?}\t", p.x, p.y, p.z);
    }
    s.push('\n');
    for e in m.edges() {
        let ed = m.edge(e);
        let _ = writeln!(s, "{}\t{}\t", ed.tail.0 + 1, ed.head.0 + 1);
    }
    s.push('\n');
    let sgn = |x: Sign| if x == Sign::Pos { "" } else { "-" };
    for f in m.faces() {
        let l = m.face_edges(f);
        let _ = write!(s, "{}\t", l.len());
        for &(e, sg) in l {
            let _ = write!(s, "{}{}\t", sgn(sg), e.0 + 1);
        }
        s.push('\n');
    }
    s.push('\n');
    for c in m.cells() {
        let l = m.cell_faces(c);
        let _ = write!(s, "{}\t", l.len());
        for &(f, sg) in l {
            let _ = write!(s, "{}{}\t", sgn(sg), f.0 + 1);
        }
        s.push('\n');
    }
    s
}

/// Write a mesh to a `.vt3d` file atomically.
pub fn write(m: &Mesh, path: &Path) -> std::io::Result<()> {
    super::write_durably(path, to_string(m).as_bytes())
}
