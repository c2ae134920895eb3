//! The state of a simulated tissue: the mesh plus the per-element properties
//! that the dynamics need, kept in dense arrays indexed by handle.
//!
//! Property arrays are as long as the mesh's slot capacities; slots of removed
//! elements hold stale values that nothing reads. A rewrite reports the
//! elements it created, and the caller gives them their properties
//! ([`Tissue::adopt_edges`], [`Tissue::adopt_faces`]), so a reused slot never
//! keeps an old element's values.
//!
//! The tissue is plain state: it computes nothing of the model. The layers
//! and face classes are written by [`crate::biology::update_layers`], which
//! bumps [`Tissue::layer_version`] whenever they change; the energy reads the
//! classes and compares versions to know when its face tensions are stale.

use crate::mesh::{CellId, EdgeId, FaceId, Mesh};
use serde::{Deserialize, Serialize};

/// The tension class of a face (docs/model.md §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaceClass {
    /// Bounds the exterior: tension `Γ`.
    Exterior,
    /// Between a living and a necrotic cell: tension `Γ_LNI`.
    LivingNecrotic,
    /// Any other face: tension `gamma_bulk` (1).
    Bulk,
}

/// A cell's layer: its distance from the exterior in the cell graph (1 for a
/// cell that owns an exterior face, [`Layer::SURFACE`]), or [`Layer::NONE`]
/// for a dead slot and for a cell not reached from the surface.
///
/// Held (and serialized, so checkpoints keep their bytes) as the depth with
/// 0 for none; the depth is read through [`Layer::depth`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(transparent)]
#[serde(transparent)]
pub struct Layer(u32);

impl Layer {
    /// No layer: a dead slot, or a cell not reached from the surface.
    pub const NONE: Layer = Layer(0);
    /// The cells that own an exterior face.
    pub const SURFACE: Layer = Layer(1);

    /// The layer at `depth` (1: [`Layer::SURFACE`]).
    ///
    /// # Panics
    /// If `depth` is 0 (no layer is [`Layer::NONE`]).
    pub const fn new(depth: u32) -> Layer {
        assert!(depth >= 1, "layers count from 1 (no layer is Layer::NONE)");
        Layer(depth)
    }

    /// The depth (1 at the surface), `None` for [`Layer::NONE`].
    pub const fn depth(self) -> Option<u32> {
        if self.0 == 0 {
            None
        } else {
            Some(self.0)
        }
    }

    /// Whether this is [`Layer::NONE`].
    pub const fn is_none(self) -> bool {
        self.0 == 0
    }

    /// The next layer inward.
    ///
    /// # Panics
    /// On [`Layer::NONE`], which has no next layer.
    pub const fn deeper(self) -> Layer {
        assert!(self.0 != 0, "Layer::NONE has no deeper layer");
        Layer(self.0 + 1)
    }
}

/// A tissue's state: its mesh and the properties of its cells, faces and
/// edges, each array indexed by handle slot. A checkpoint stores it whole
/// except the face classes and the layer version.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Tissue {
    /// The topology and vertex positions. After a topological change made
    /// through it, call [`Tissue::sync_capacity`] or the `adopt_*` methods.
    pub mesh: Mesh,
    /// Simulated time, in `τ`.
    pub time: f64,
    /// Preferred volume `V0` of each cell.
    pub target_volume: Vec<f64>,
    /// Whether each cell is growing (its `V0` rising towards division).
    pub growing: Vec<bool>,
    /// The layer of each cell slot ([`Layer::NONE`] for a dead slot or a
    /// cell not reached from the surface); written by biology.
    pub layer: Vec<Layer>,
    /// Tension class of each face slot, from the layers and `λ`; written by
    /// biology with the layers (not stored in checkpoints: a loaded tissue is
    /// classified again from its stored layers).
    #[serde(skip)]
    pub face_class: Vec<FaceClass>,
    /// Counts the changes of `layer` and `face_class` (0: never classified).
    #[serde(skip)]
    pub layer_version: u64,
    /// The mesh (lineage, topology version) and `λ` that `layer` and
    /// `face_class` were last computed for by
    /// [`crate::biology::update_layers`], which then updates them from the
    /// mesh's change log instead of from scratch (so `layer` must not be
    /// written by anything else in between).
    #[serde(skip)]
    pub(crate) layers_for: Option<(u64, u64, u32)>,
    /// Active line tension `γ_e` of each edge.
    pub edge_tension: Vec<f64>,
    /// Time at which each edge was made (its age is `time − birth`).
    pub edge_birth: Vec<f64>,
    /// Time at which each face was made.
    pub face_birth: Vec<f64>,
}

impl Tissue {
    /// A tissue at rest at time 0: every `V0 = 1`, no cell growing, every edge
    /// tension `gamma0`, and every element old enough to transform; no layers
    /// or face classes yet ([`crate::biology::new_tissue`] makes one with them).
    pub fn new(mesh: Mesh, gamma0: f64) -> Self {
        let mut t = Tissue {
            mesh,
            time: 0.0,
            target_volume: Vec::new(),
            growing: Vec::new(),
            layer: Vec::new(),
            face_class: Vec::new(),
            layer_version: 0,
            layers_for: None,
            edge_tension: Vec::new(),
            edge_birth: Vec::new(),
            face_birth: Vec::new(),
        };
        t.sync_capacity();
        for x in t.edge_tension.iter_mut() {
            *x = gamma0;
        }
        t
    }

    /// Grow the property arrays to the mesh's capacities (new slots get
    /// neutral values: `V0 = 1`, not growing, tension 0, born long ago); a
    /// rewrite's caller then adopts the new elements.
    pub fn sync_capacity(&mut self) {
        self.target_volume.resize(self.mesh.cell_capacity(), 1.0);
        self.growing.resize(self.mesh.cell_capacity(), false);
        self.layer.resize(self.mesh.cell_capacity(), Layer::NONE);
        self.edge_tension.resize(self.mesh.edge_capacity(), 0.0);
        self.edge_birth
            .resize(self.mesh.edge_capacity(), f64::NEG_INFINITY);
        self.face_birth
            .resize(self.mesh.face_capacity(), f64::NEG_INFINITY);
    }

    /// Give newly made edges their birth time and a tension from `draw`
    /// (which sees the tissue with the new edges in place).
    pub fn adopt_edges(&mut self, edges: &[EdgeId], mut draw: impl FnMut(&Tissue, EdgeId) -> f64) {
        self.sync_capacity();
        for &e in edges {
            let g = draw(self, e);
            self.edge_birth[e.idx()] = self.time;
            self.edge_tension[e.idx()] = g;
        }
    }

    /// Give newly made faces their birth time.
    pub fn adopt_faces(&mut self, faces: &[FaceId]) {
        self.sync_capacity();
        for &f in faces {
            self.face_birth[f.idx()] = self.time;
        }
    }

    /// Give a newly made cell its properties.
    pub fn adopt_cell(&mut self, c: CellId, target_volume: f64) {
        self.sync_capacity();
        self.target_volume[c.idx()] = target_volume;
        self.growing[c.idx()] = false;
    }

    /// Age of an edge at the current time.
    pub fn edge_age(&self, e: EdgeId) -> f64 {
        self.time - self.edge_birth[e.idx()]
    }

    /// Store the mesh along a space-filling curve ([`crate::mesh::morton_order`]
    /// and [`Mesh::renumbered`]) for memory locality, and carry every
    /// property along: the same tissue, other handles for its vertices, edges
    /// and faces (the cells keep theirs when no cell slot is dead, as in a
    /// simulation). The layers and face classes move as they are; their next
    /// update starts from scratch (a new mesh lineage), which gives the same
    /// result. Returns the maps old slot → new handle.
    pub fn renumber_spatially(&mut self) -> crate::mesh::Renumbering {
        self.sync_capacity();
        self.face_class
            .resize(self.mesh.face_capacity(), FaceClass::Bulk);
        let (vs, es, fs) = crate::mesh::morton_order(&self.mesh);
        let (mesh, r) = self.mesh.renumbered(&vs, &es, &fs);
        fn carry<T: Clone, I: Copy>(
            map: &[Option<I>],
            idx: impl Fn(I) -> usize,
            len: usize,
            old: &[T],
            fill: T,
        ) -> Vec<T> {
            let mut new = vec![fill; len];
            for (o, n) in map.iter().enumerate() {
                if let Some(n) = n {
                    new[idx(*n)] = old[o].clone();
                }
            }
            new
        }
        let (ne, nf, nc) = (
            mesh.edge_capacity(),
            mesh.face_capacity(),
            mesh.cell_capacity(),
        );
        self.edge_tension = carry(&r.edge, |e| e.idx(), ne, &self.edge_tension, 0.0);
        self.edge_birth = carry(&r.edge, |e| e.idx(), ne, &self.edge_birth, 0.0);
        self.face_birth = carry(&r.face, |f| f.idx(), nf, &self.face_birth, 0.0);
        self.face_class = carry(&r.face, |f| f.idx(), nf, &self.face_class, FaceClass::Bulk);
        self.target_volume = carry(&r.cell, |c| c.idx(), nc, &self.target_volume, 1.0);
        self.growing = carry(&r.cell, |c| c.idx(), nc, &self.growing, false);
        self.layer = carry(&r.cell, |c| c.idx(), nc, &self.layer, Layer::NONE);
        self.mesh = mesh;
        self.layers_for = None;
        self.layer_version += 1;
        r
    }
}
