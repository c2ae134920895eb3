//! The topology store: vertices, oriented edges, faces as oriented edge loops and
//! cells as signed face sets, with the reverse incidences kept in step.
//!
//! Forward incidence (what a face or cell *is*) is set through a handful of
//! primitive mutations; each primitive updates the reverse incidences
//! (vertex → edges, edge → faces, face → cells) at once, so queries never scan
//! the mesh. Removed elements leave a hole whose slot is reused (last freed,
//! first reused), so live handles stay valid for ever. Every primitive can be
//! journaled ([`Mesh::begin`], [`Mesh::rollback`], [`Mesh::commit`]): a rewrite
//! that fails a check is undone exactly.

use super::ids::{CellId, EdgeId, FaceId, Region, Sign, VertexId};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A point or vector in 3D.
pub type Vec3 = Vector3<f64>;

/// An oriented edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Edge {
    /// The vertex the edge starts from.
    pub tail: VertexId,
    /// The vertex the edge points to.
    pub head: VertexId,
}

impl Edge {
    /// The vertex at which this edge starts when traversed with sign `s`.
    #[inline]
    pub fn start(&self, s: Sign) -> VertexId {
        match s {
            Sign::Pos => self.tail,
            Sign::Neg => self.head,
        }
    }
    /// The vertex at which this edge ends when traversed with sign `s`.
    #[inline]
    pub fn end(&self, s: Sign) -> VertexId {
        match s {
            Sign::Pos => self.head,
            Sign::Neg => self.tail,
        }
    }
    /// The other end of the edge, if `v` is one of its ends.
    pub fn other(&self, v: VertexId) -> Option<VertexId> {
        if v == self.tail {
            Some(self.head)
        } else if v == self.head {
            Some(self.tail)
        } else {
            None
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct Face {
    edges: Vec<(EdgeId, Sign)>,
    /// `verts[k]` is the start of the `k`-th oriented edge (derived, kept in step).
    verts: Vec<VertexId>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
enum Undo {
    AddVertex(VertexId),
    SetPos(VertexId, Vec3),
    AddEdge(EdgeId),
    SetEdge(EdgeId, Edge),
    RemoveEdge(EdgeId, Edge),
    AddFace(FaceId),
    SetFace(FaceId, Vec<(EdgeId, Sign)>),
    RemoveFace(FaceId, Vec<(EdgeId, Sign)>),
    AddCell(CellId),
    SetCell(CellId, Vec<(FaceId, Sign)>),
    RemoveCell(CellId, Vec<(FaceId, Sign)>),
    RemoveVertex(VertexId, Vec3),
}

/// The topology and vertex positions of a tissue.
#[derive(Debug, Default, Serialize, Deserialize)]
pub struct Mesh {
    positions: Vec<Vec3>,
    vertex_alive: Vec<bool>,
    vertex_edges: Vec<Vec<EdgeId>>,
    edges: Vec<Option<Edge>>,
    edge_faces: Vec<Vec<FaceId>>,
    faces: Vec<Option<Face>>,
    face_cells: Vec<Vec<(CellId, Sign)>>,
    cells: Vec<Option<Vec<(FaceId, Sign)>>>,
    free_vertices: Vec<VertexId>,
    free_edges: Vec<EdgeId>,
    free_faces: Vec<FaceId>,
    free_cells: Vec<CellId>,
    n_live: [usize; 4],
    /// Incremented by every topological change; caches compare against it.
    topology_version: u64,
    #[serde(skip)]
    journal: Option<Vec<Undo>>,
    #[serde(skip)]
    changes: ChangeLog,
}

/// The faces and cells touched by topological changes, for caches that
/// update themselves instead of rebuilding ([`Mesh::changes_since`]).
///
/// A face is logged when its edge loop, its vertex loop or its cells change
/// (or it is made or removed); a cell when its faces change, together with
/// every cell on the other side of a face it gained or lost (so the cells
/// whose neighbours changed are all logged). Each entry carries the
/// topology version after its change. The log is not stored in checkpoints;
/// a clone or a loaded mesh starts a new *lineage* with an empty log, so a
/// cache built for one mesh never applies another's changes.
#[derive(Debug)]
struct ChangeLog {
    lineage: u64,
    /// The log holds every change after this version.
    from: u64,
    faces: Vec<(u64, FaceId)>,
    cells: Vec<(u64, CellId)>,
    edges: Vec<(u64, EdgeId)>,
}

/// The log is dropped (and restarted from the current version) beyond this
/// many entries, or beyond the mesh's element slots if there are more
/// ([`Mesh::change_log_limit`]); a cache older than that rebuilds in full.
/// Scaling with the mesh keeps the full rebuilds (each O(slots)) to one per
/// O(slots) logged changes whatever the size: a fixed limit was dropped
/// every few steps at 10⁴–10⁵ cells, whose steps log changes in proportion
/// to their transitions (docs/performance.md).
const CHANGE_LOG_LIMIT: usize = 1 << 16;

fn new_lineage() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

impl Default for ChangeLog {
    fn default() -> Self {
        ChangeLog {
            lineage: new_lineage(),
            from: 0,
            faces: Vec::new(),
            cells: Vec::new(),
            edges: Vec::new(),
        }
    }
}

impl Clone for ChangeLog {
    /// A new lineage with an empty log: a copy's changes are its own. (The
    /// log then covers nothing before the copy's current version, which
    /// [`Mesh::clone`] sets.)
    fn clone(&self) -> Self {
        ChangeLog {
            lineage: new_lineage(),
            from: u64::MAX,
            faces: Vec::new(),
            cells: Vec::new(),
            edges: Vec::new(),
        }
    }
}

/// The faces and cells touched since a version ([`Mesh::changes_since`]),
/// each possibly more than once, in the order of their changes.
#[derive(Clone, Copy, Debug)]
pub struct Changes<'a> {
    faces: &'a [(u64, FaceId)],
    cells: &'a [(u64, CellId)],
    edges: &'a [(u64, EdgeId)],
}

impl<'a> Changes<'a> {
    /// The faces touched (possibly repeated; some may be dead now).
    pub fn faces(&self) -> impl Iterator<Item = FaceId> + 'a {
        self.faces.iter().map(|&(_, f)| f)
    }
    /// The cells touched (possibly repeated; some may be dead now).
    pub fn cells(&self) -> impl Iterator<Item = CellId> + 'a {
        self.cells.iter().map(|&(_, c)| c)
    }
    /// The edges whose ends or faces changed (possibly repeated; some may
    /// be dead now).
    pub fn edges(&self) -> impl Iterator<Item = EdgeId> + 'a {
        self.edges.iter().map(|&(_, e)| e)
    }
    /// Whether nothing was touched.
    pub fn is_empty(&self) -> bool {
        self.faces.is_empty() && self.cells.is_empty() && self.edges.is_empty()
    }
}

impl Clone for Mesh {
    /// A copy with its own lineage, whose change log starts at the copy's
    /// version ([`Mesh::changes_since`]).
    fn clone(&self) -> Self {
        let mut changes = self.changes.clone();
        changes.from = self.topology_version;
        Mesh {
            positions: self.positions.clone(),
            vertex_alive: self.vertex_alive.clone(),
            vertex_edges: self.vertex_edges.clone(),
            edges: self.edges.clone(),
            edge_faces: self.edge_faces.clone(),
            faces: self.faces.clone(),
            face_cells: self.face_cells.clone(),
            cells: self.cells.clone(),
            free_vertices: self.free_vertices.clone(),
            free_edges: self.free_edges.clone(),
            free_faces: self.free_faces.clone(),
            free_cells: self.free_cells.clone(),
            n_live: self.n_live,
            topology_version: self.topology_version,
            journal: self.journal.clone(),
            changes,
        }
    }
}

fn remove_item<T: PartialEq>(v: &mut Vec<T>, x: &T) {
    if let Some(i) = v.iter().position(|y| y == x) {
        v.remove(i);
    }
}

impl Mesh {
    /// An empty mesh.
    pub fn new() -> Self {
        Self::default()
    }

    // ----- sizes and iteration -------------------------------------------------

    /// Number of live vertices.
    pub fn n_vertices(&self) -> usize {
        self.n_live[0]
    }
    /// Number of live edges.
    pub fn n_edges(&self) -> usize {
        self.n_live[1]
    }
    /// Number of live faces.
    pub fn n_faces(&self) -> usize {
        self.n_live[2]
    }
    /// Number of live cells.
    pub fn n_cells(&self) -> usize {
        self.n_live[3]
    }
    /// Number of vertex slots (live or not): the length of vertex property arrays.
    pub fn vertex_capacity(&self) -> usize {
        self.positions.len()
    }
    /// Number of edge slots (live or not): the length of edge property arrays.
    pub fn edge_capacity(&self) -> usize {
        self.edges.len()
    }
    /// Number of face slots (live or not): the length of face property arrays.
    pub fn face_capacity(&self) -> usize {
        self.faces.len()
    }
    /// Number of cell slots (live or not): the length of cell property arrays.
    pub fn cell_capacity(&self) -> usize {
        self.cells.len()
    }
    /// A counter bumped by every topological change (not by moving vertices): caches
    /// keyed on it rebuild when it changes.
    pub fn topology_version(&self) -> u64 {
        self.topology_version
    }
    /// An identity of this mesh's history: a clone or a loaded mesh gets a
    /// new one. With [`Mesh::topology_version`] it names a topology.
    pub fn lineage(&self) -> u64 {
        self.changes.lineage
    }
    /// The faces and cells touched by the topological changes after
    /// `version` of this mesh's lineage, or `None` if the log does not reach
    /// back that far (another lineage, or a version before the log's start):
    /// then a cache must rebuild in full.
    pub fn changes_since(&self, lineage: u64, version: u64) -> Option<Changes<'_>> {
        let log = &self.changes;
        if lineage != log.lineage || version < log.from || version > self.topology_version {
            return None;
        }
        let f0 = log.faces.partition_point(|&(v, _)| v <= version);
        let c0 = log.cells.partition_point(|&(v, _)| v <= version);
        let e0 = log.edges.partition_point(|&(v, _)| v <= version);
        Some(Changes {
            faces: &log.faces[f0..],
            cells: &log.cells[c0..],
            edges: &log.edges[e0..],
        })
    }
    fn touch_face(&mut self, f: FaceId) {
        self.changes.faces.push((self.topology_version, f));
        self.trim_log();
    }
    fn touch_cell(&mut self, c: CellId) {
        self.changes.cells.push((self.topology_version, c));
        self.trim_log();
    }
    fn touch_edges(&mut self, edges: &[(EdgeId, Sign)]) {
        let v = self.topology_version;
        self.changes
            .edges
            .extend(edges.iter().map(|&(e, _)| (v, e)));
        self.trim_log();
    }
    /// The number of entries beyond which the change log is dropped: the
    /// larger of `CHANGE_LOG_LIMIT` and the face, cell and edge slots.
    pub fn change_log_limit(&self) -> usize {
        CHANGE_LOG_LIMIT.max(self.faces.len() + self.cells.len() + self.edges.len())
    }
    fn trim_log(&mut self) {
        self.trim_log_at(self.change_log_limit());
    }
    /// Forgets the logged changes up to and including `version`, which
    /// every cache of this mesh has read (the simulation calls it once a
    /// step with the version at the start of the previous step). A cache
    /// still older then gets `None` from [`Mesh::changes_since`] and rebuilds
    /// in full, as after a drop; what it computes is the same either way.
    /// So the log holds about one step's changes instead of filling up to
    /// [`Mesh::change_log_limit`] and being dropped.
    pub fn forget_changes_through(&mut self, version: u64) {
        let version = version.min(self.topology_version);
        let log = &mut self.changes;
        if version <= log.from {
            return;
        }
        fn upto<T>(v: &[(u64, T)], version: u64) -> usize {
            v.partition_point(|&(w, _)| w <= version)
        }
        let f = upto(&log.faces, version);
        let c = upto(&log.cells, version);
        let e = upto(&log.edges, version);
        log.faces.drain(..f);
        log.cells.drain(..c);
        log.edges.drain(..e);
        log.from = version;
    }
    /// Drops the log if it holds more than `limit` entries.
    fn trim_log_at(&mut self, limit: usize) {
        let log = &mut self.changes;
        if log.faces.len() + log.cells.len() + log.edges.len() > limit {
            log.faces.clear();
            log.cells.clear();
            log.edges.clear();
            log.from = self.topology_version;
        }
    }

    /// The live vertices, in ascending slot order.
    pub fn vertices(&self) -> impl Iterator<Item = VertexId> + '_ {
        self.vertex_alive
            .iter()
            .enumerate()
            .filter(|(_, a)| **a)
            .map(|(i, _)| VertexId::from_idx(i))
    }
    /// The live edges, in ascending slot order.
    pub fn edges(&self) -> impl Iterator<Item = EdgeId> + '_ {
        self.edges
            .iter()
            .enumerate()
            .filter(|(_, e)| e.is_some())
            .map(|(i, _)| EdgeId::from_idx(i))
    }
    /// The live faces, in ascending slot order.
    pub fn faces(&self) -> impl Iterator<Item = FaceId> + '_ {
        self.faces
            .iter()
            .enumerate()
            .filter(|(_, f)| f.is_some())
            .map(|(i, _)| FaceId::from_idx(i))
    }
    /// The live cells, in ascending slot order.
    pub fn cells(&self) -> impl Iterator<Item = CellId> + '_ {
        self.cells
            .iter()
            .enumerate()
            .filter(|(_, c)| c.is_some())
            .map(|(i, _)| CellId::from_idx(i))
    }

    /// Whether `v` names a live vertex (`false` for a freed or out-of-range slot).
    pub fn vertex_alive(&self, v: VertexId) -> bool {
        self.vertex_alive.get(v.idx()).copied().unwrap_or(false)
    }
    /// Whether `e` names a live edge (`false` for a freed or out-of-range slot).
    pub fn edge_alive(&self, e: EdgeId) -> bool {
        matches!(self.edges.get(e.idx()), Some(Some(_)))
    }
    /// Whether `f` names a live face (`false` for a freed or out-of-range slot).
    pub fn face_alive(&self, f: FaceId) -> bool {
        matches!(self.faces.get(f.idx()), Some(Some(_)))
    }
    /// Whether `c` names a live cell (`false` for a freed or out-of-range slot).
    pub fn cell_alive(&self, c: CellId) -> bool {
        matches!(self.cells.get(c.idx()), Some(Some(_)))
    }

    // ----- element access ----------------------------------------------------------

    /// A vertex's position, in units of `V0^(1/3)`.
    #[inline]
    pub fn pos(&self, v: VertexId) -> Vec3 {
        self.positions[v.idx()]
    }
    /// All vertex positions, indexed by [`VertexId::idx`] (dead slots included).
    #[inline]
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }
    /// Mutable positions for the integrator (not journaled: geometry, not topology).
    #[inline]
    pub fn positions_mut(&mut self) -> &mut [Vec3] {
        &mut self.positions
    }
    /// An edge's ends. Panics on a dead edge.
    #[inline]
    pub fn edge(&self, e: EdgeId) -> Edge {
        self.edges[e.idx()].expect("dead edge")
    }
    /// A face's loop: its edges in order, each with `σ` (`Pos` when the loop runs
    /// tail → head). Panics on a dead face.
    #[inline]
    pub fn face_edges(&self, f: FaceId) -> &[(EdgeId, Sign)] {
        &self.faces[f.idx()].as_ref().expect("dead face").edges
    }
    /// The face's vertices in loop order (`k`-th = start of the `k`-th edge).
    #[inline]
    pub fn face_vertices(&self, f: FaceId) -> &[VertexId] {
        &self.faces[f.idx()].as_ref().expect("dead face").verts
    }
    /// A cell's faces, each with `Σ` (`Pos` when the face's normal points out of
    /// the cell). Panics on a dead cell.
    #[inline]
    pub fn cell_faces(&self, c: CellId) -> &[(FaceId, Sign)] {
        self.cells[c.idx()].as_ref().expect("dead cell")
    }
    /// The edges that end at a vertex (4 in a valid tissue), in no particular order.
    #[inline]
    pub fn vertex_edges(&self, v: VertexId) -> &[EdgeId] {
        &self.vertex_edges[v.idx()]
    }
    /// The faces whose loops use an edge (3 in a valid tissue), in no particular order.
    #[inline]
    pub fn edge_faces(&self, e: EdgeId) -> &[FaceId] {
        &self.edge_faces[e.idx()]
    }
    /// The real cells bounded by a face, with the face's `Σ` for each.
    #[inline]
    pub fn face_cells(&self, f: FaceId) -> &[(CellId, Sign)] {
        &self.face_cells[f.idx()]
    }

    // ----- region queries: the exterior is a cell --------------------------------------

    /// The two regions a face separates, each with the face's `Σ` for it.
    /// A face bounded by one real cell has the exterior on its other side.
    /// `None` for a face with no cell or more than two.
    pub fn face_regions(&self, f: FaceId) -> Option<[(Region, Sign); 2]> {
        match self.face_cells(f) {
            [(a, sa), (b, sb)] => Some([(Region::Cell(*a), *sa), (Region::Cell(*b), *sb)]),
            [(a, sa)] => Some([(Region::Cell(*a), *sa), (Region::Exterior, sa.flip())]),
            _ => None,
        }
    }
    /// The face's `Σ` as seen from `r`, if `r` is on one of its sides.
    pub fn face_sign_in(&self, f: FaceId, r: Region) -> Option<Sign> {
        self.face_regions(f)?
            .iter()
            .find(|(q, _)| *q == r)
            .map(|(_, s)| *s)
    }
    /// The region on the other side of `f` from `r`.
    pub fn other_region(&self, f: FaceId, r: Region) -> Option<Region> {
        let [(a, _), (b, _)] = self.face_regions(f)?;
        if a == r {
            Some(b)
        } else if b == r {
            Some(a)
        } else {
            None
        }
    }
    /// Whether a face bounds the exterior.
    #[inline]
    pub fn is_exterior_face(&self, f: FaceId) -> bool {
        self.face_cells(f).len() == 1
    }
    /// A cell's exterior faces (exactly one for a surface cell of a valid tissue).
    pub fn exterior_faces_of(&self, c: CellId) -> impl Iterator<Item = FaceId> + '_ {
        self.cell_faces(c)
            .iter()
            .map(|(f, _)| *f)
            .filter(|&f| self.is_exterior_face(f))
    }
    /// Whether a cell has an exterior face (layer 1, docs/model.md §4).
    pub fn is_surface_cell(&self, c: CellId) -> bool {
        self.exterior_faces_of(c).next().is_some()
    }
    /// The regions adjacent to a cell across its faces, in face order.
    pub fn cell_neighbors(&self, c: CellId) -> Vec<(Region, FaceId)> {
        let me = Region::Cell(c);
        self.cell_faces(c)
            .iter()
            .filter_map(|&(f, _)| self.other_region(f, me).map(|r| (r, f)))
            .collect()
    }
    /// The face between two regions, if any (the first found).
    pub fn shared_face(&self, a: Region, b: Region) -> Option<FaceId> {
        let (c, other) = match (a, b) {
            (Region::Cell(c), o) => (c, o),
            (Region::Exterior, Region::Cell(c)) => (c, Region::Exterior),
            _ => return None,
        };
        self.cell_faces(c)
            .iter()
            .map(|(f, _)| *f)
            .find(|&f| self.other_region(f, Region::Cell(c)) == Some(other))
    }
    /// The distinct regions around an edge, sorted.
    pub fn edge_regions(&self, e: EdgeId) -> Vec<Region> {
        let mut out = Vec::with_capacity(3);
        for &f in self.edge_faces(e) {
            if let Some(rs) = self.face_regions(f) {
                for (r, _) in rs {
                    if !out.contains(&r) {
                        out.push(r);
                    }
                }
            }
        }
        out.sort();
        out
    }
    /// The distinct regions around a vertex, sorted.
    pub fn vertex_regions(&self, v: VertexId) -> Vec<Region> {
        let mut out = Vec::with_capacity(4);
        for &e in self.vertex_edges(v) {
            for r in self.edge_regions(e) {
                if !out.contains(&r) {
                    out.push(r);
                }
            }
        }
        out.sort();
        out
    }
    /// The distinct faces around a vertex.
    pub fn vertex_faces(&self, v: VertexId) -> Vec<FaceId> {
        let mut out = Vec::with_capacity(6);
        for &e in self.vertex_edges(v) {
            for &f in self.edge_faces(e) {
                if !out.contains(&f) {
                    out.push(f);
                }
            }
        }
        out
    }
    /// The faces around an edge in cyclic order: consecutive faces share a region.
    /// Falls back to storage order when the faces do not form one cycle.
    pub fn faces_around_edge_cyclic(&self, e: EdgeId) -> Vec<FaceId> {
        let fs = self.edge_faces(e);
        let n = fs.len();
        if n <= 3 {
            // Any order of at most three faces is cyclic (up to direction).
            return fs.to_vec();
        }
        let regs: Vec<Option<[(Region, Sign); 2]>> =
            fs.iter().map(|&f| self.face_regions(f)).collect();
        let mut order = vec![0usize];
        let mut used = vec![false; n];
        used[0] = true;
        let Some(first) = regs[0] else {
            return fs.to_vec();
        };
        let mut via = first[1].0;
        for _ in 1..n {
            let next = (0..n)
                .find(|&j| !used[j] && regs[j].is_some_and(|r| r[0].0 == via || r[1].0 == via));
            let Some(j) = next else {
                return fs.to_vec();
            };
            used[j] = true;
            order.push(j);
            let r = regs[j].unwrap();
            via = if r[0].0 == via { r[1].0 } else { r[0].0 };
        }
        order.into_iter().map(|j| fs[j]).collect()
    }
    /// The distinct vertices of a cell.
    pub fn cell_vertices(&self, c: CellId) -> Vec<VertexId> {
        let mut out: Vec<VertexId> = self
            .cell_faces(c)
            .iter()
            .flat_map(|&(f, _)| self.face_vertices(f).iter().copied())
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }
    /// The edge joining two vertices, if any.
    pub fn edge_between(&self, a: VertexId, b: VertexId) -> Option<EdgeId> {
        self.vertex_edges(a)
            .iter()
            .copied()
            .find(|&e| self.edge(e).other(a) == Some(b))
    }
    /// The position of `e`'s occurrence in `f`'s loop.
    pub fn edge_position_in_face(&self, f: FaceId, e: EdgeId) -> Option<usize> {
        self.face_edges(f).iter().position(|(x, _)| *x == e)
    }
    /// An edge's length `L_e`, in units of `V0^(1/3)`.
    pub fn edge_length(&self, e: EdgeId) -> f64 {
        let ed = self.edge(e);
        (self.pos(ed.head) - self.pos(ed.tail)).norm()
    }

    // ----- journal ---------------------------------------------------------------

    /// Start recording primitive mutations so that they can be undone.
    pub fn begin(&mut self) {
        self.journal = Some(Vec::new());
    }
    /// Keep the mutations made since [`Mesh::begin`].
    pub fn commit(&mut self) {
        self.journal = None;
    }
    /// Undo every mutation made since [`Mesh::begin`], in reverse order.
    pub fn rollback(&mut self) {
        let Some(mut j) = self.journal.take() else {
            return;
        };
        while let Some(u) = j.pop() {
            match u {
                Undo::AddVertex(v) => self.remove_vertex(v),
                Undo::SetPos(v, p) => self.positions[v.idx()] = p,
                Undo::AddEdge(e) => self.remove_edge(e),
                Undo::SetEdge(e, ed) => self.set_edge_ends(e, ed.tail, ed.head),
                Undo::RemoveEdge(e, ed) => self.revive_edge(e, ed),
                Undo::AddFace(f) => self.remove_face(f),
                Undo::SetFace(f, l) => self.set_face_edges(f, l),
                Undo::RemoveFace(f, l) => self.revive_face(f, l),
                Undo::AddCell(c) => self.remove_cell(c),
                Undo::SetCell(c, l) => self.set_cell_faces(c, l),
                Undo::RemoveCell(c, l) => self.revive_cell(c, l),
                Undo::RemoveVertex(v, p) => self.revive_vertex(v, p),
            }
        }
        self.journal = None;
    }
    fn log(&mut self, u: Undo) {
        if let Some(j) = self.journal.as_mut() {
            j.push(u);
        }
    }

    // ----- primitive mutations -----------------------------------------------------

    /// A new vertex at `p` with no edges (journaled); reuses the last freed slot.
    pub fn add_vertex(&mut self, p: Vec3) -> VertexId {
        self.topology_version += 1;
        self.n_live[0] += 1;
        let v = if let Some(v) = self.free_vertices.pop() {
            self.positions[v.idx()] = p;
            self.vertex_alive[v.idx()] = true;
            v
        } else {
            self.positions.push(p);
            self.vertex_alive.push(true);
            self.vertex_edges.push(Vec::new());
            VertexId::from_idx(self.positions.len() - 1)
        };
        self.log(Undo::AddVertex(v));
        v
    }
    fn revive_vertex(&mut self, v: VertexId, p: Vec3) {
        remove_item(&mut self.free_vertices, &v);
        self.positions[v.idx()] = p;
        self.vertex_alive[v.idx()] = true;
        self.n_live[0] += 1;
        self.topology_version += 1;
    }
    /// Move a vertex as part of a rewrite (journaled).
    pub fn set_pos(&mut self, v: VertexId, p: Vec3) {
        let old = self.positions[v.idx()];
        self.log(Undo::SetPos(v, old));
        self.positions[v.idx()] = p;
    }
    /// Remove a vertex that no edge uses any more.
    pub fn remove_vertex(&mut self, v: VertexId) {
        debug_assert!(self.vertex_edges[v.idx()].is_empty(), "{v} still has edges");
        if !self.vertex_alive[v.idx()] {
            return;
        }
        self.log(Undo::RemoveVertex(v, self.positions[v.idx()]));
        self.vertex_alive[v.idx()] = false;
        self.free_vertices.push(v);
        self.n_live[0] -= 1;
        self.topology_version += 1;
    }

    /// A new edge `tail → head` in no face yet (journaled); reuses the last freed slot.
    pub fn add_edge(&mut self, tail: VertexId, head: VertexId) -> EdgeId {
        self.topology_version += 1;
        self.n_live[1] += 1;
        let ed = Edge { tail, head };
        let e = if let Some(e) = self.free_edges.pop() {
            self.edges[e.idx()] = Some(ed);
            e
        } else {
            self.edges.push(Some(ed));
            self.edge_faces.push(Vec::new());
            EdgeId::from_idx(self.edges.len() - 1)
        };
        self.vertex_edges[tail.idx()].push(e);
        self.vertex_edges[head.idx()].push(e);
        self.log(Undo::AddEdge(e));
        e
    }
    fn revive_edge(&mut self, e: EdgeId, ed: Edge) {
        remove_item(&mut self.free_edges, &e);
        self.edges[e.idx()] = Some(ed);
        self.vertex_edges[ed.tail.idx()].push(e);
        self.vertex_edges[ed.head.idx()].push(e);
        self.n_live[1] += 1;
        self.topology_version += 1;
    }
    /// Re-attach an edge to new end vertices; faces using it follow.
    pub fn set_edge_ends(&mut self, e: EdgeId, tail: VertexId, head: VertexId) {
        let old = self.edge(e);
        self.log(Undo::SetEdge(e, old));
        remove_item(&mut self.vertex_edges[old.tail.idx()], &e);
        remove_item(&mut self.vertex_edges[old.head.idx()], &e);
        self.edges[e.idx()] = Some(Edge { tail, head });
        self.vertex_edges[tail.idx()].push(e);
        self.vertex_edges[head.idx()].push(e);
        self.topology_version += 1;
        self.changes.edges.push((self.topology_version, e));
        for f in self.edge_faces[e.idx()].clone() {
            self.refresh_face_vertices(f);
            self.touch_face(f);
        }
    }
    /// Remove an edge that no face uses any more.
    pub fn remove_edge(&mut self, e: EdgeId) {
        debug_assert!(self.edge_faces[e.idx()].is_empty(), "{e} still in faces");
        let Some(ed) = self.edges[e.idx()] else {
            return;
        };
        self.log(Undo::RemoveEdge(e, ed));
        remove_item(&mut self.vertex_edges[ed.tail.idx()], &e);
        remove_item(&mut self.vertex_edges[ed.head.idx()], &e);
        self.edges[e.idx()] = None;
        self.free_edges.push(e);
        self.n_live[1] -= 1;
        self.topology_version += 1;
    }

    fn loop_vertices(&self, edges: &[(EdgeId, Sign)]) -> Vec<VertexId> {
        edges.iter().map(|&(e, s)| self.edge(e).start(s)).collect()
    }
    fn refresh_face_vertices(&mut self, f: FaceId) {
        let verts = self.loop_vertices(self.face_edges(f));
        self.faces[f.idx()].as_mut().unwrap().verts = verts;
    }
    fn attach_face(&mut self, f: FaceId, edges: &[(EdgeId, Sign)]) {
        for &(e, _) in edges {
            let ef = &mut self.edge_faces[e.idx()];
            if !ef.contains(&f) {
                ef.push(f);
            }
        }
    }
    fn detach_face(&mut self, f: FaceId, edges: &[(EdgeId, Sign)]) {
        for &(e, _) in edges {
            remove_item(&mut self.edge_faces[e.idx()], &f);
        }
    }

    /// A new face with the given oriented edge loop (no cell yet).
    pub fn add_face(&mut self, edges: Vec<(EdgeId, Sign)>) -> FaceId {
        self.topology_version += 1;
        self.n_live[2] += 1;
        let verts = self.loop_vertices(&edges);
        let face = Face {
            edges: edges.clone(),
            verts,
        };
        let f = if let Some(f) = self.free_faces.pop() {
            self.faces[f.idx()] = Some(face);
            f
        } else {
            self.faces.push(Some(face));
            self.face_cells.push(Vec::new());
            FaceId::from_idx(self.faces.len() - 1)
        };
        self.attach_face(f, &edges);
        self.log(Undo::AddFace(f));
        self.touch_face(f);
        self.touch_edges(&edges);
        f
    }
    fn revive_face(&mut self, f: FaceId, edges: Vec<(EdgeId, Sign)>) {
        remove_item(&mut self.free_faces, &f);
        let verts = self.loop_vertices(&edges);
        self.attach_face(f, &edges);
        self.n_live[2] += 1;
        self.topology_version += 1;
        self.touch_face(f);
        self.touch_edges(&edges);
        self.faces[f.idx()] = Some(Face { edges, verts });
    }
    /// Replace a face's edge loop.
    pub fn set_face_edges(&mut self, f: FaceId, edges: Vec<(EdgeId, Sign)>) {
        let old = self.face_edges(f).to_vec();
        self.detach_face(f, &old);
        self.attach_face(f, &edges);
        let verts = self.loop_vertices(&edges);
        self.topology_version += 1;
        self.touch_face(f);
        self.touch_edges(&old);
        self.touch_edges(&edges);
        self.faces[f.idx()] = Some(Face { edges, verts });
        self.log(Undo::SetFace(f, old));
    }
    /// Remove a face that no cell uses any more.
    pub fn remove_face(&mut self, f: FaceId) {
        debug_assert!(self.face_cells[f.idx()].is_empty(), "{f} still in cells");
        let Some(face) = self.faces[f.idx()].take() else {
            return;
        };
        self.detach_face(f, &face.edges);
        self.free_faces.push(f);
        self.n_live[2] -= 1;
        self.topology_version += 1;
        self.touch_face(f);
        self.touch_edges(&face.edges);
        self.log(Undo::RemoveFace(f, face.edges));
    }

    /// Log `c`, the faces `faces` and every cell now on them (call after
    /// the version bump: on attaching, after it; on detaching, before it
    /// too, so the cells that were on the other side are logged).
    fn touch_cell_faces(&mut self, c: CellId, faces: &[(FaceId, Sign)]) {
        self.touch_cell(c);
        for &(f, _) in faces {
            self.touch_face(f);
            for k in 0..self.face_cells[f.idx()].len() {
                let d = self.face_cells[f.idx()][k].0;
                self.touch_cell(d);
            }
        }
    }
    fn attach_cell(&mut self, c: CellId, faces: &[(FaceId, Sign)]) {
        for &(f, s) in faces {
            let fc = &mut self.face_cells[f.idx()];
            if !fc.iter().any(|(x, _)| *x == c) {
                fc.push((c, s));
            }
        }
    }
    fn detach_cell(&mut self, c: CellId, faces: &[(FaceId, Sign)]) {
        for &(f, _) in faces {
            self.face_cells[f.idx()].retain(|(x, _)| *x != c);
        }
    }
    /// A new cell bounded by the given signed faces.
    pub fn add_cell(&mut self, faces: Vec<(FaceId, Sign)>) -> CellId {
        self.topology_version += 1;
        self.n_live[3] += 1;
        let c = if let Some(c) = self.free_cells.pop() {
            c
        } else {
            self.cells.push(None);
            CellId::from_idx(self.cells.len() - 1)
        };
        self.attach_cell(c, &faces);
        self.touch_cell_faces(c, &faces);
        self.cells[c.idx()] = Some(faces);
        self.log(Undo::AddCell(c));
        c
    }
    fn revive_cell(&mut self, c: CellId, faces: Vec<(FaceId, Sign)>) {
        remove_item(&mut self.free_cells, &c);
        self.attach_cell(c, &faces);
        self.n_live[3] += 1;
        self.topology_version += 1;
        self.touch_cell_faces(c, &faces);
        self.cells[c.idx()] = Some(faces);
    }
    /// Replace a cell's signed face set.
    pub fn set_cell_faces(&mut self, c: CellId, faces: Vec<(FaceId, Sign)>) {
        let old = self.cell_faces(c).to_vec();
        self.topology_version += 1;
        self.touch_cell_faces(c, &old);
        self.detach_cell(c, &old);
        self.attach_cell(c, &faces);
        self.touch_cell_faces(c, &faces);
        self.cells[c.idx()] = Some(faces);
        self.log(Undo::SetCell(c, old));
    }
    /// Remove a cell (its faces stay).
    pub fn remove_cell(&mut self, c: CellId) {
        let Some(faces) = self.cells[c.idx()].take() else {
            return;
        };
        self.topology_version += 1;
        self.touch_cell_faces(c, &faces);
        self.detach_cell(c, &faces);
        self.log(Undo::RemoveCell(c, faces));
        self.free_cells.push(c);
        self.n_live[3] -= 1;
    }

    // ----- construction and compaction --------------------------------------------

    /// Build a mesh from polygons given as vertex loops. Each face names the
    /// cell(s) it bounds: `inner` is the cell its loop's right-hand normal points
    /// out of (`Σ = +1`), `outer` the cell on the other side (`Σ = −1`), or `None`
    /// for the exterior. Edges are created once per vertex pair, directed from the
    /// lower to the higher vertex index.
    pub fn from_polygons(
        positions: Vec<Vec3>,
        faces: &[(Vec<usize>, usize, Option<usize>)],
        n_cells: usize,
    ) -> Result<Mesh, super::MeshError> {
        use std::collections::HashMap;
        let nv = positions.len();
        let mut m = Mesh::new();
        for p in positions {
            m.add_vertex(p);
        }
        let mut edge_of: HashMap<(usize, usize), EdgeId> = HashMap::new();
        let mut cell_faces: Vec<Vec<(FaceId, Sign)>> = vec![Vec::new(); n_cells];
        for (fi, (loop_, inner, outer)) in faces.iter().enumerate() {
            if loop_.len() < 3 {
                return Err(super::MeshError::Invalid(format!(
                    "polygon {fi} has {} vertices (at least 3 needed)",
                    loop_.len()
                )));
            }
            let mut edges = Vec::with_capacity(loop_.len());
            for k in 0..loop_.len() {
                let a = loop_[k];
                let b = loop_[(k + 1) % loop_.len()];
                if a >= nv || b >= nv || a == b {
                    return Err(super::MeshError::Invalid(format!(
                        "polygon {fi} has a bad vertex pair ({a}, {b})"
                    )));
                }
                let key = (a.min(b), a.max(b));
                let e = *edge_of.entry(key).or_insert_with(|| {
                    m.add_edge(VertexId::from_idx(key.0), VertexId::from_idx(key.1))
                });
                edges.push((e, Sign::from_bool(a < b)));
            }
            let f = m.add_face(edges);
            if *inner >= n_cells || outer.is_some_and(|o| o >= n_cells) {
                return Err(super::MeshError::Invalid(format!(
                    "polygon {fi} names a cell beyond {n_cells}"
                )));
            }
            cell_faces[*inner].push((f, Sign::Pos));
            if let Some(o) = outer {
                cell_faces[*o].push((f, Sign::Neg));
            }
        }
        for cf in cell_faces {
            m.add_cell(cf);
        }
        Ok(m)
    }

    /// Renumber every element densely (live elements keep their relative order).
    /// Returns the maps old slot → new handle, for property arrays.
    pub fn compact(&self) -> (Mesh, Renumbering) {
        let vs: Vec<VertexId> = self.vertices().collect();
        let es: Vec<EdgeId> = self.edges().collect();
        let fs: Vec<FaceId> = self.faces().collect();
        self.compact_in_order(&vs, &es, &fs)
    }

    /// [`Mesh::compact`] with the vertices, edges and faces stored in the
    /// given orders (each a permutation of the live elements; cells keep
    /// their relative order), e.g. [`crate::mesh::morton_order`]'s.
    pub fn compact_in_order(
        &self,
        vertices: &[VertexId],
        edges: &[EdgeId],
        faces: &[FaceId],
    ) -> (Mesh, Renumbering) {
        self.rebuilt_in_order(vertices, edges, faces)
    }

    /// The same tissue with its vertices, edges and faces stored densely in
    /// the given orders (each a permutation of the live elements); the cells
    /// keep their relative order, so with no dead cell slot (a simulation
    /// never removes a cell) every cell keeps its handle. Unlike
    /// [`Mesh::compact`], the copy continues this mesh's topology versions
    /// (one past it, with a new lineage and an empty change log), so every
    /// cache keyed on the version alone sees a new topology. Returns the maps
    /// old slot → new handle, for property arrays.
    pub fn renumbered(
        &self,
        vertices: &[VertexId],
        edges: &[EdgeId],
        faces: &[FaceId],
    ) -> (Mesh, Renumbering) {
        let (mut m, r) = self.rebuilt_in_order(vertices, edges, faces);
        m.topology_version = self.topology_version + 1;
        m.changes = ChangeLog::default();
        m.changes.from = m.topology_version;
        (m, r)
    }

    fn rebuilt_in_order(
        &self,
        vertices: &[VertexId],
        edges: &[EdgeId],
        faces: &[FaceId],
    ) -> (Mesh, Renumbering) {
        assert!(
            vertices.len() == self.n_vertices()
                && edges.len() == self.n_edges()
                && faces.len() == self.n_faces(),
            "a renumbering lists every live element once"
        );
        let mut r = Renumbering::default();
        let mut m = Mesh::new();
        r.vertex = vec![None; self.vertex_capacity()];
        for &v in vertices {
            assert!(self.vertex_alive(v) && r.vertex[v.idx()].is_none());
            r.vertex[v.idx()] = Some(m.add_vertex(self.pos(v)));
        }
        r.edge = vec![None; self.edge_capacity()];
        for &e in edges {
            assert!(self.edge_alive(e) && r.edge[e.idx()].is_none());
            let ed = self.edge(e);
            r.edge[e.idx()] = Some(m.add_edge(
                r.vertex[ed.tail.idx()].unwrap(),
                r.vertex[ed.head.idx()].unwrap(),
            ));
        }
        r.face = vec![None; self.face_capacity()];
        for &f in faces {
            assert!(self.face_alive(f) && r.face[f.idx()].is_none());
            let l = self
                .face_edges(f)
                .iter()
                .map(|&(e, s)| (r.edge[e.idx()].unwrap(), s))
                .collect();
            r.face[f.idx()] = Some(m.add_face(l));
        }
        r.cell = vec![None; self.cell_capacity()];
        for c in self.cells() {
            let l = self
                .cell_faces(c)
                .iter()
                .map(|&(f, s)| (r.face[f.idx()].unwrap(), s))
                .collect();
            r.cell[c.idx()] = Some(m.add_cell(l));
        }
        (m, r)
    }
}

/// Old slot → new handle maps produced by [`Mesh::compact`] and
/// [`Mesh::renumbered`].
#[derive(Clone, Debug, Default)]
pub struct Renumbering {
    /// Old vertex slot → new handle (`None` for a slot that was dead).
    pub vertex: Vec<Option<VertexId>>,
    /// Old edge slot → new handle (`None` for a slot that was dead).
    pub edge: Vec<Option<EdgeId>>,
    /// Old face slot → new handle (`None` for a slot that was dead).
    pub face: Vec<Option<FaceId>>,
    /// Old cell slot → new handle (`None` for a slot that was dead).
    pub cell: Vec<Option<CellId>>,
}

#[cfg(test)]
mod tests {
    use super::CHANGE_LOG_LIMIT;

    /// Past the fixed limit the log is dropped on a small mesh and kept on one
    /// with more slots than that (10,648 cells), whose caches can then still
    /// update themselves.
    #[test]
    fn the_change_log_is_kept_up_to_the_mesh_slots() {
        for (n, kept) in [(3, false), (22, true)] {
            let mut m = crate::testkit::cube_block(n);
            // An empty log, as after a drop (building the mesh logged its
            // every element).
            m.topology_version += 1;
            m.trim_log_at(0);
            let (lineage, v0) = (m.lineage(), m.topology_version());
            let touches = CHANGE_LOG_LIMIT + 10;
            assert_eq!(m.change_log_limit() >= touches, kept, "{n}³ block");
            m.topology_version += 1;
            let f = m.faces().next().unwrap();
            for _ in 0..touches {
                m.touch_face(f);
            }
            let changes = m.changes_since(lineage, v0);
            assert_eq!(changes.is_some(), kept, "{n}³ block");
            if let Some(c) = changes {
                assert_eq!(c.faces.len(), touches);
            }
        }
    }

    /// Forgetting the changes through a version keeps those after it for
    /// the caches at that version or later, and sends older caches to a full
    /// rebuild (`None`), never to an incomplete list.
    #[test]
    fn forgotten_changes_leave_newer_ones_whole() {
        let mut m = crate::testkit::cube_block(3);
        let lineage = m.lineage();
        let faces: Vec<_> = m.faces().take(3).collect();
        let v0 = m.topology_version();
        for &f in &faces {
            m.topology_version += 1;
            m.touch_face(f);
        }
        let (v1, v2) = (v0 + 1, v0 + 2);
        m.forget_changes_through(v1);
        assert!(m.changes_since(lineage, v0).is_none());
        let c = m.changes_since(lineage, v1).unwrap();
        assert_eq!(
            c.faces.iter().map(|&(_, f)| f).collect::<Vec<_>>(),
            faces[1..]
        );
        assert_eq!(m.changes_since(lineage, v2).unwrap().faces.len(), 1);
        // Forgetting an older version again changes nothing.
        m.forget_changes_through(v0);
        assert_eq!(m.changes_since(lineage, v1).unwrap().faces.len(), 2);
    }
}
