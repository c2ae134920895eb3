//! `spheroid._spheroid`: the compiled core of the `spheroid` Python package.
//!
//! A thin layer over the `spheroid` library: every configuration check, the
//! start, the step, the run loop, the measures and the file formats are the
//! library's, so the package computes the same bits as the command line.
//! This layer converts: Python values to configuration values, library
//! errors to Python exceptions (a panic to `RuntimeError`), meshes to NumPy
//! arrays. It releases the GIL while it steps and takes it back every few
//! milliseconds to let Python handle signals (Ctrl-C stops at a step's end).
//! The Python side (`spheroid/__init__.py`) adds progress bars, run folders
//! as Python objects, pandas and PyVista.

mod study;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{
    PyFileNotFoundError, PyKeyError, PyOSError, PyPermissionError, PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use pyo3::IntoPyObjectExt;
use spheroid::io::config::Config;
use spheroid::io::output::RunFolder;
use spheroid::mesh::{Mesh, Vec3};
use spheroid::run::{RunError, RunState};
use spheroid::sim::{SimParams, Simulation};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

create_exception!(
    _spheroid,
    SimulationError,
    PyRuntimeError,
    "The dynamics failed: a non-finite force, an inverted or vanishing cell, an exploding step."
);

/// How often a stepping thread takes the GIL back to let Python handle
/// signals (Ctrl-C).
const SIGNAL_EVERY: Duration = Duration::from_millis(5);
/// How often a progress object is told how far a run is.
const PROGRESS_EVERY: Duration = Duration::from_millis(200);

// ----- errors -------------------------------------------------------------------------

/// An OS error of `kind` with `msg` as the matching Python exception.
fn os_error(kind: std::io::ErrorKind, msg: String) -> PyErr {
    match kind {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
        _ => PyOSError::new_err(msg),
    }
}

fn config_error(e: spheroid::io::config::ConfigError) -> PyErr {
    match &e {
        spheroid::io::config::ConfigError::Io { source, .. } => {
            os_error(source.kind(), e.to_string())
        }
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn input_error(e: spheroid::io::InputError) -> PyErr {
    match &e {
        spheroid::io::InputError::Io { source, .. } => os_error(source.kind(), e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn checkpoint_error(e: spheroid::io::checkpoint::CheckpointError) -> PyErr {
    match &e {
        spheroid::io::checkpoint::CheckpointError::Io { source, .. } => {
            os_error(source.kind(), e.to_string())
        }
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn start_error(e: spheroid::start::StartError) -> PyErr {
    match e {
        spheroid::start::StartError::Read(e) => input_error(e),
        e if e.is_input() => PyValueError::new_err(e.to_string()),
        e => SimulationError::new_err(e.to_string()),
    }
}

fn run_error(e: RunError) -> PyErr {
    match &e {
        RunError::Numerical { .. } => SimulationError::new_err(e.to_string()),
        RunError::Write { source, .. } => os_error(source.kind(), e.to_string()),
    }
}

/// The message of a panic's payload.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Run `f`, turning a panic into a `RuntimeError` (never a crash of the
/// interpreter, never PyO3's `PanicException`, which is not an `Exception`).
fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|p| {
        Err(PyRuntimeError::new_err(format!(
            "internal error in spheroid (a bug: please report it): {}",
            panic_message(p.as_ref())
        )))
    })
}

/// A test hook: a panic inside the library's code path, which must reach
/// Python as a `RuntimeError`.
#[pyfunction]
fn _panic_for_test(msg: &str) -> PyResult<()> {
    guard(|| panic!("{msg}"))
}

// ----- values ---------------------------------------------------------------------------

/// A configuration value as a Python object.
fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_bound_py_any(py)?,
        toml::Value::Integer(i) => i.into_bound_py_any(py)?,
        toml::Value::Float(x) => x.into_bound_py_any(py)?,
        toml::Value::Boolean(b) => b.into_bound_py_any(py)?,
        toml::Value::Datetime(d) => d.to_string().into_bound_py_any(py)?,
        toml::Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| toml_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, toml_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A Python object as a configuration value (its type is checked by the
/// library against the key's).
fn py_to_toml(ob: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if ob.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(ob.extract()?));
    }
    if ob.is_instance_of::<PyInt>() {
        let i: i64 = ob.extract()?;
        return Ok(toml::Value::Integer(i));
    }
    if ob.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(ob.extract()?));
    }
    if ob.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(ob.extract()?));
    }
    if let Ok(p) = ob.extract::<PathBuf>() {
        return Ok(toml::Value::String(p.display().to_string()));
    }
    if ob.is_instance_of::<PyList>() || ob.is_instance_of::<PyTuple>() || ob.hasattr("tolist")? {
        let seq = if ob.hasattr("tolist")? {
            ob.call_method0("tolist")?
        } else {
            ob.clone()
        };
        if !seq.is_instance_of::<PyList>() && !seq.is_instance_of::<PyTuple>() {
            return py_to_toml(&seq);
        }
        let items = seq
            .try_iter()?
            .map(|x| py_to_toml(&x?))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    if let Ok(i) = ob.call_method0("__index__") {
        return py_to_toml(&i);
    }
    if let Ok(x) = ob.call_method0("__float__") {
        return py_to_toml(&x);
    }
    Err(PyValueError::new_err(format!(
        "a configuration value must be a bool, an integer, a float, a string or a list, got {}",
        ob.get_type().name()?
    )))
}

/// A JSON value as a Python object (`null` as `None`).
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value as J;
    Ok(match v {
        J::Null => py.None().into_bound(py),
        J::Bool(b) => b.into_bound_py_any(py)?,
        J::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_bound_py_any(py)?,
            (_, Some(i)) => i.into_bound_py_any(py)?,
            _ => n.as_f64().unwrap_or(f64::NAN).into_bound_py_any(py)?,
        },
        J::String(s) => s.into_bound_py_any(py)?,
        J::Array(a) => PyList::new(
            py,
            a.iter()
                .map(|x| json_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?,
        )?
        .into_any(),
        J::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// `spheroid.<module>.<name>`, a helper of the package's Python side.
fn helper<'py>(py: Python<'py>, module: &str, name: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import(format!("spheroid.{module}"))?.getattr(name)
}

/// The progress object for a `progress` argument (`spheroid._progress.make`).
fn progress_object(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    default: bool,
    what: &str,
) -> PyResult<Option<Py<PyAny>>> {
    let arg = match progress {
        Some(p) => p.clone(),
        None => PyBool::new(py, default).to_owned().into_any(),
    };
    let p = helper(py, "_progress", "make")?.call1((arg, what))?;
    Ok((!p.is_none()).then(|| p.unbind()))
}

fn vec3(x: [f64; 3]) -> Vec3 {
    Vec3::new(x[0], x[1], x[2])
}

// ----- configuration --------------------------------------------------------------------

/// The origin that the library's messages name for values set from Python.
const ORIGIN: &str = "Config";

/// A run configuration: every key of `configs/default.toml`, resolved and
/// checked by the library exactly as the command line resolves a file and
/// its `--set` overrides.
#[pyclass(module = "spheroid._spheroid", name = "Config", from_py_object)]
#[derive(Clone)]
struct PyConfig {
    inner: Config,
}

#[pymethods]
impl PyConfig {
    /// The built-in default (`configs/default.toml`), with `overrides`
    /// (dotted key → value) applied in order.
    #[new]
    #[pyo3(signature = (overrides=None))]
    fn new(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut c = PyConfig {
            inner: Config::default(),
        };
        if let Some(d) = overrides {
            for (k, v) in d.iter() {
                c.__setitem__(&k.extract::<String>()?, &v)?;
            }
        }
        Ok(c)
    }

    /// Read a TOML configuration file (missing keys take their defaults);
    /// a relative `mesh.initial` is relative to the file.
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<Self> {
        guard(|| {
            Config::load(Some(&path), &[])
                .map(|inner| PyConfig { inner })
                .map_err(config_error)
        })
    }

    /// Resolve TOML text over the default; errors name `source`.
    #[staticmethod]
    #[pyo3(signature = (text, source="TOML text"))]
    fn from_toml_str(text: &str, source: &str) -> PyResult<Self> {
        guard(|| {
            Config::from_toml_str(text, source)
                .map(|inner| PyConfig { inner })
                .map_err(config_error)
        })
    }

    /// The resolved configuration as TOML, every key included (what a run
    /// folder's `config.toml` holds).
    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    /// Every dotted key of the schema.
    #[staticmethod]
    fn keys() -> Vec<String> {
        Config::keys()
    }

    fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        match self.inner.value(key) {
            Some(v) if !v.is_table() => toml_to_py(py, &v),
            _ => Err(PyKeyError::new_err(format!(
                "unknown key '{key}' (Config.keys() lists them)"
            ))),
        }
    }

    /// Set a key, checked as `--set KEY=VALUE` is: a bad key or value raises
    /// `ValueError` with the command line's message (its origin `Config`).
    fn __setitem__(&mut self, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = py_to_toml(value)?;
        guard(|| {
            self.inner = self
                .inner
                .with_value(key, v, ORIGIN)
                .map_err(config_error)?;
            Ok(())
        })
    }

    fn __contains__(&self, key: &str) -> bool {
        Config::keys().iter().any(|k| k == key)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .extract::<PyRef<PyConfig>>()
            .is_ok_and(|o| o.inner == self.inner)
    }

    fn __repr__(&self) -> String {
        let changed: Vec<String> = Config::keys()
            .into_iter()
            .filter(|k| Config::default().value(k) != self.inner.value(k))
            .map(|k| {
                format!(
                    "{k}={}",
                    self.inner
                        .value(&k)
                        .map(|v| v.to_string())
                        .unwrap_or_default()
                )
            })
            .collect();
        format!("Config({})", changed.join(", "))
    }

    fn copy(&self) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let cls = py.get_type::<PyConfig>();
        let from = cls.getattr("from_toml_str")?;
        (from, (self.inner.to_toml_string(), "pickled Config")).into_pyobject(py)
    }
}

// ----- arrays of a mesh -----------------------------------------------------------------

/// Dense indices of a mesh's live elements: the `k`-th live vertex, face,
/// edge or cell (in handle order, the order of the `.vtu` and `.vt3d`
/// writers) is row `k` of every array.
struct Index {
    vertex: Vec<u32>,
    cell: Vec<i64>,
}

const NONE: u32 = u32::MAX;

impl Index {
    fn new(m: &Mesh) -> Self {
        let mut vertex = vec![NONE; m.vertex_capacity()];
        for (k, v) in m.vertices().enumerate() {
            vertex[v.idx()] = k as u32;
        }
        let mut cell = vec![-1; m.cell_capacity()];
        for (k, c) in m.cells().enumerate() {
            cell[c.idx()] = k as i64;
        }
        Index { vertex, cell }
    }
}

fn vertices_array<'py>(py: Python<'py>, m: &Mesh) -> Bound<'py, PyArray2<f64>> {
    points_array(py, m.n_vertices(), m.vertices().map(|v| m.pos(v)))
}

/// The arrays of `faces()`: offsets, vertices, regions.
type FaceArrays<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<i64>>,
);

/// `(offsets, vertices, regions)`: face `k` is `vertices[offsets[k]:offsets[k+1]]`
/// in loop order; `regions[k]` its two sides `[the cell its normal points
/// out of, the other one]`, `-1` for the exterior. The sides come from the
/// cells' face lists (one walk over the cells, not one look-up per face).
fn faces_arrays<'py>(py: Python<'py>, m: &Mesh) -> FaceArrays<'py> {
    let ix = Index::new(m);
    let n = m.n_faces();
    let mut face = vec![NONE; m.face_capacity()];
    let mut corners = 0;
    for (k, f) in m.faces().enumerate() {
        face[f.idx()] = k as u32;
        corners += m.face_vertices(f).len();
    }
    let mut offsets = Vec::with_capacity(n + 1);
    let mut verts = Vec::with_capacity(corners);
    offsets.push(0i64);
    for f in m.faces() {
        verts.extend(m.face_vertices(f).iter().map(|v| ix.vertex[v.idx()] as i64));
        offsets.push(verts.len() as i64);
    }
    let mut regions = vec![-1i64; 2 * n];
    for (k, c) in m.cells().enumerate() {
        for &(f, s) in m.cell_faces(c) {
            let side = usize::from(s != spheroid::mesh::Sign::Pos);
            regions[2 * face[f.idx()] as usize + side] = k as i64;
        }
    }
    let regions = Array2::from_shape_vec((n, 2), regions).expect("two sides per face");
    (
        PyArray1::from_vec(py, offsets),
        PyArray1::from_vec(py, verts),
        regions.into_pyarray(py),
    )
}

fn edges_array<'py>(py: Python<'py>, m: &Mesh) -> Bound<'py, PyArray2<i64>> {
    let ix = Index::new(m);
    let mut flat = Vec::with_capacity(2 * m.n_edges());
    for e in m.edges() {
        let ed = m.edge(e);
        flat.push(ix.vertex[ed.start(spheroid::mesh::Sign::Pos).idx()] as i64);
        flat.push(ix.vertex[ed.end(spheroid::mesh::Sign::Pos).idx()] as i64);
    }
    Array2::from_shape_vec((m.n_edges(), 2), flat)
        .expect("two ends per edge")
        .into_pyarray(py)
}

/// Per-slot values of the live cells as an array in cell order.
fn cells_array<'py>(py: Python<'py>, m: &Mesh, by_slot: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, m.cells().map(|c| by_slot[c.idx()]).collect())
}

fn side_histogram<'py>(py: Python<'py>, m: &Mesh) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (n, k) in spheroid::analysis::side_histogram(m) {
        d.set_item(n, k)?;
    }
    Ok(d)
}

/// `S` of the central section normal to `normal`, or its six-section
/// statistics (`sections`); `None` when undefined.
fn reduced_perimeter<'py>(
    py: Python<'py>,
    m: &Mesh,
    normal: Vec3,
    sections: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let section_error = |e: spheroid::analysis::SectionError| match e {
        spheroid::analysis::SectionError::BadPlane => PyValueError::new_err(e.to_string()),
        e => PyRuntimeError::new_err(e.to_string()),
    };
    if !sections {
        let s = spheroid::analysis::central_section(m, normal)
            .map_err(section_error)?
            .reduced_perimeter();
        return s.into_bound_py_any(py);
    }
    match spheroid::analysis::sections::s_over_sections(m).map_err(section_error)? {
        None => Ok(py.None().into_bound(py)),
        Some(st) => {
            let d = PyDict::new(py);
            d.set_item("mean", st.mean)?;
            d.set_item("std", st.std)?;
            d.set_item("values", PyArray1::from_slice(py, &st.values))?;
            let normals: Vec<f64> = spheroid::analysis::sections::section_directions()
                .iter()
                .flat_map(|n| [n.x, n.y, n.z])
                .collect();
            d.set_item(
                "normals",
                Array2::from_shape_vec((normals.len() / 3, 3), normals)
                    .expect("3 components")
                    .into_pyarray(py),
            )?;
            Ok(d.into_any())
        }
    }
}

/// `n` points as an `(n, 3)` array.
fn points_array<'py>(
    py: Python<'py>,
    n: usize,
    pts: impl Iterator<Item = Vec3>,
) -> Bound<'py, PyArray2<f64>> {
    let mut flat = Vec::with_capacity(3 * n);
    for p in pts {
        flat.extend_from_slice(&[p.x, p.y, p.z]);
    }
    Array2::from_shape_vec((n, 3), flat)
        .expect("3 coordinates per point")
        .into_pyarray(py)
}

/// The cut by the plane through `point` (default: the tissue centre) with
/// normal `normal`, as polygons.
fn cross_section<'py>(
    py: Python<'py>,
    m: &Mesh,
    normal: Vec3,
    point: Option<Vec3>,
) -> PyResult<Bound<'py, PyDict>> {
    let point = point.unwrap_or_else(|| spheroid::geometry::tissue_centre(m));
    let sec = spheroid::analysis::cross_section(m, point, normal).map_err(|e| match e {
        spheroid::analysis::SectionError::BadPlane => PyValueError::new_err(e.to_string()),
        e => PyRuntimeError::new_err(e.to_string()),
    })?;
    let ix = Index::new(m);
    let d = PyDict::new(py);
    let p = &sec.plane;
    d.set_item("point", PyArray1::from_slice(py, p.point.as_slice()))?;
    d.set_item("normal", PyArray1::from_slice(py, p.normal.as_slice()))?;
    d.set_item("u", PyArray1::from_slice(py, p.u.as_slice()))?;
    d.set_item("v", PyArray1::from_slice(py, p.v.as_slice()))?;
    let (mut cells, mut loops, mut areas) = (Vec::new(), Vec::new(), Vec::new());
    for c in &sec.cells {
        for l in &c.loops {
            cells.push(ix.cell[c.cell.idx()]);
            loops.push(points_array(py, l.len(), l.iter().copied()));
            areas.push(spheroid::analysis::section::loop_area(p, l));
        }
    }
    d.set_item("cells", PyArray1::from_vec(py, cells))?;
    d.set_item("loops", PyList::new(py, loops)?)?;
    d.set_item("areas", PyArray1::from_vec(py, areas))?;
    let outline: Vec<_> = sec
        .outline
        .iter()
        .map(|l| points_array(py, l.len(), l.iter().copied()))
        .collect();
    d.set_item("outline", PyList::new(py, outline)?)?;
    d.set_item("reduced_perimeter", sec.reduced_perimeter())?;
    Ok(d)
}

/// Write a mesh (`.vt3d`, or `.vtu` with `cell_data`).
fn save_mesh(
    m: &Mesh,
    cell_data: &[(&str, spheroid::io::vtu::CellValues)],
    path: &Path,
) -> PyResult<()> {
    let io =
        |e: std::io::Error| os_error(e.kind(), format!("{}: cannot write: {e}", path.display()));
    use spheroid::io::MeshFormat;
    match MeshFormat::of(path).map_err(input_error)? {
        MeshFormat::Vt3d => spheroid::io::vt3d::write(m, path).map_err(io),
        MeshFormat::Vtu => spheroid::io::vtu::write(m, cell_data, path)
            .map_err(|e| PyOSError::new_err(format!("{}: cannot write: {e}", path.display()))),
    }
}

fn cell_values<'py>(py: Python<'py>, v: &spheroid::io::vtu::CellValues) -> Bound<'py, PyAny> {
    use spheroid::io::vtu::CellValues::*;
    match v {
        Float64(x) => PyArray1::from_slice(py, x).into_any(),
        Int64(x) => PyArray1::from_slice(py, x).into_any(),
        UInt8(x) => PyArray1::from_slice(py, x).into_any(),
    }
}

// ----- meshes ---------------------------------------------------------------------------

/// A tissue's mesh read from a file (a snapshot, a final state, a start):
/// its geometry as NumPy arrays, its measures, and for a `.vtu` snapshot
/// the cells' data it holds.
#[pyclass(module = "spheroid._spheroid", name = "Mesh", subclass)]
struct PyMesh {
    mesh: Mesh,
    cell_data: spheroid::io::vtu::CellData,
}

impl PyMesh {
    fn new(mesh: Mesh, cell_data: spheroid::io::vtu::CellData) -> Self {
        PyMesh { mesh, cell_data }
    }

    fn mesh(&self) -> &Mesh {
        &self.mesh
    }
}

#[pymethods]
impl PyMesh {
    /// Read a `.vt3d` or `.vtu` mesh (validated as the command line does).
    #[staticmethod]
    fn read(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        py.detach(|| {
            guard(|| {
                if spheroid::io::MeshFormat::of(&path).ok() == Some(spheroid::io::MeshFormat::Vtu) {
                    let (mesh, cell_data) = spheroid::io::vtu::read_with(
                        &path,
                        Some(spheroid::mesh::ValidateOptions::default()),
                    )
                    .map_err(input_error)?;
                    Ok(PyMesh::new(mesh, cell_data))
                } else {
                    let mesh = spheroid::io::read_mesh(&path).map_err(input_error)?;
                    Ok(PyMesh::new(mesh, Vec::new()))
                }
            })
        })
    }

    #[getter]
    fn n_cells(&self) -> usize {
        self.mesh().n_cells()
    }
    #[getter]
    fn n_vertices(&self) -> usize {
        self.mesh().n_vertices()
    }
    #[getter]
    fn n_faces(&self) -> usize {
        self.mesh().n_faces()
    }
    #[getter]
    fn n_edges(&self) -> usize {
        self.mesh().n_edges()
    }
    /// Vertex positions, `(n_vertices, 3)`.
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vertices_array(py, self.mesh())
    }
    /// `(face_offsets, face_vertices, face_regions)` in one pass.
    fn faces<'py>(&self, py: Python<'py>) -> PyResult<FaceArrays<'py>> {
        Ok(faces_arrays(py, self.mesh()))
    }
    /// Edge ends `(n_edges, 2)`, tail then head.
    #[getter]
    fn edges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        edges_array(py, self.mesh())
    }
    /// Cell volumes.
    #[getter]
    fn cell_volumes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = guard(|| Ok(spheroid::geometry::cell_volumes(self.mesh())))?;
        Ok(cells_array(py, self.mesh(), &v))
    }
    /// The cells' data of a `.vtu` snapshot (`layer`, `necrotic`, `volume`,
    /// `target_volume`, `growing`); empty for a `.vt3d`.
    #[getter]
    fn cell_data<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, v) in &self.cell_data {
            d.set_item(name, cell_values(py, v))?;
        }
        Ok(d)
    }
    fn reduced_volume(&self) -> f64 {
        spheroid::analysis::reduced_volume(self.mesh())
    }
    #[pyo3(signature = (normal=[0.0, 0.0, 1.0], sections=false))]
    fn reduced_perimeter<'py>(
        &self,
        py: Python<'py>,
        normal: [f64; 3],
        sections: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        guard(|| reduced_perimeter(py, self.mesh(), vec3(normal), sections))
    }
    fn side_histogram<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        side_histogram(py, self.mesh())
    }
    #[pyo3(signature = (normal=[0.0, 0.0, 1.0], point=None))]
    fn cross_section<'py>(
        &self,
        py: Python<'py>,
        normal: [f64; 3],
        point: Option<[f64; 3]>,
    ) -> PyResult<Bound<'py, PyDict>> {
        guard(|| cross_section(py, self.mesh(), vec3(normal), point.map(vec3)))
    }
    /// The mesh as a PyVista `UnstructuredGrid` of polyhedra with the
    /// cells' data (needs pyvista).
    fn to_pyvista<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        helper(slf.py(), "_pyvista", "to_pyvista")?.call1((slf,))
    }
    /// Write the mesh as `.vt3d` or `.vtu` (by extension; a `.vtu` keeps the
    /// cells' data).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let data: Vec<(&str, spheroid::io::vtu::CellValues)> = self
            .cell_data
            .iter()
            .map(|(n, v)| (n.as_str(), v.clone()))
            .collect();
        py.detach(|| guard(|| save_mesh(self.mesh(), &data, &path)))
    }
}

// ----- driving long work -------------------------------------------------------------

/// What a long piece of work and the calling thread share: the stop request
/// (Ctrl-C) and the latest progress report.
#[derive(Default)]
struct Control {
    stop: AtomicBool,
    report: Mutex<Option<(u64, u64, String)>>,
}

impl Control {
    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
    fn report(&self, pos: u64, total: u64, msg: String) {
        if let Ok(mut r) = self.report.lock() {
            *r = Some((pos, total, msg));
        }
    }
}

/// The library's progress reports, kept for the calling thread to show.
struct Reports<'a>(&'a Control);

impl spheroid::run::Progress for Reports<'_> {
    fn update(&mut self, pos: u64, total: u64, msg: &str) {
        self.0.report(pos, total, msg.to_string());
    }
    fn finish(&mut self, _: &str) {}
}

/// Run `work` on `pool` with the GIL released, while the calling thread
/// (Python's main thread, the one that can handle signals) takes the GIL
/// back every [`SIGNAL_EVERY`] to let Python handle signals and every
/// [`PROGRESS_EVERY`] to show the latest report on `progress`. A signal
/// handler that raises (Ctrl-C: `KeyboardInterrupt`) sets the stop request,
/// which `work` reads at its step boundaries; the error is returned beside
/// `work`'s result, for the caller to raise once the state is consistent. A
/// panic in `work` becomes a `RuntimeError`. The last report is shown once
/// more when `work` ends.
fn drive<T: Send>(
    py: Python<'_>,
    pool: &rayon::ThreadPool,
    progress: Option<&Py<PyAny>>,
    work: impl FnOnce(&Control) -> PyResult<T> + Send,
) -> (PyResult<T>, Option<PyErr>) {
    let ctl = Control::default();
    let mut interrupt = None;
    let res = py.detach(|| {
        let (tx, rx) = std::sync::mpsc::channel();
        pool.in_place_scope(|s| {
            let ctl = &ctl;
            s.spawn(move |_| {
                let _ = tx.send(guard(|| work(ctl)));
            });
            let mut last_report: Option<Instant> = None;
            loop {
                match rx.recv_timeout(SIGNAL_EVERY) {
                    Ok(r) => break r,
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                        break Err(PyRuntimeError::new_err(
                            "internal error: the work ended without a result",
                        ))
                    }
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                }
                let due =
                    progress.is_some() && last_report.is_none_or(|t| t.elapsed() >= PROGRESS_EVERY);
                Python::attach(|py| {
                    if due {
                        last_report = Some(Instant::now());
                        let latest = ctl.report.lock().ok().and_then(|r| r.clone());
                        if let (Some(p), Some((pos, total, msg))) = (progress, latest) {
                            // A failing progress object must not stop the work.
                            let _ = p.call_method1(py, "update", (pos, total, msg));
                        }
                    }
                    if interrupt.is_none() {
                        if let Err(e) = py.check_signals() {
                            interrupt = Some(e);
                            ctl.stop.store(true, Ordering::Relaxed);
                        }
                    }
                });
            }
        })
    });
    // The last report, once more: a short run may end before the first
    // report was due, and a progress bar should end where the work did.
    if let Some(p) = progress {
        if let Some((pos, total, msg)) = ctl.report.lock().ok().and_then(|r| r.clone()) {
            let _ = p.call_method1(py, "update", (pos, total, msg));
        }
    }
    (res, interrupt)
}

/// Tell `progress` that the work is done.
fn close(py: Python<'_>, progress: Option<&Py<PyAny>>, msg: &str) {
    if let Some(p) = progress {
        let _ = p.call_method1(py, "close", (msg,));
    }
}

// ----- simulations ----------------------------------------------------------------------

/// A simulation: the library's run state (configuration, tissue, generator,
/// counters, the rows of its time series) and the thread pool it steps on.
#[pyclass(module = "spheroid._spheroid", name = "Simulation", subclass)]
struct PySimulation {
    state: RunState,
    pool: rayon::ThreadPool,
    threads: usize,
    /// `start.json` of the start (written into the run folders).
    start: serde_json::Value,
    /// Why the state may be damaged (a step failed outside a run folder).
    damaged: Option<String>,
    /// The folder of the last `run(out=...)`, which a next `run` may go on in.
    folder: Option<PathBuf>,
}

fn pool(threads: usize) -> PyResult<rayon::ThreadPool> {
    if threads == 0 {
        return Err(PyValueError::new_err("threads: must be at least 1"));
    }
    spheroid::sys::thread_pool(threads).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

impl PySimulation {
    fn begin(
        py: Python<'_>,
        cfg: Config,
        threads: usize,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Self> {
        let origin = ORIGIN;
        cfg.check_memory(None, None, origin).map_err(config_error)?;
        let pool = pool(threads)?;
        let (res, interrupt) = drive(py, &pool, progress.as_ref(), |ctl| {
            spheroid::start::initial_mesh(&cfg, threads > 1, &mut Reports(ctl)).map_err(start_error)
        });
        close(py, progress.as_ref(), "relaxed");
        let (mesh, report) = res?;
        if let Some(e) = interrupt {
            return Err(e);
        }
        let start = spheroid::start::start_record(&cfg, &mesh, report);
        let (sim, _) = Simulation::begin(&cfg, mesh);
        Ok(PySimulation {
            state: RunState::new(cfg, sim),
            pool,
            threads,
            start,
            damaged: None,
            folder: None,
        })
    }

    fn usable(&self) -> PyResult<()> {
        match &self.damaged {
            Some(why) => Err(SimulationError::new_err(format!(
                "{why}; the state may be damaged: restore a checkpoint to go on"
            ))),
            None => Ok(()),
        }
    }

    fn params(&self) -> SimParams {
        self.state.params()
    }

    fn mesh(&self) -> &Mesh {
        &self.state.sim.tissue.mesh
    }

    /// A per-cell property in dense cell order.
    fn per_cell<T: Copy + numpy::Element>(
        &self,
        py: Python<'_>,
        f: impl Fn(usize) -> T,
    ) -> Py<PyArray1<T>> {
        let v: Vec<T> = self.mesh().cells().map(|c| f(c.idx())).collect();
        PyArray1::from_vec(py, v).unbind()
    }
}

#[pymethods]
impl PySimulation {
    /// The start of a run of `config` (default: the built-in default): the
    /// generated aggregate relaxed to rest, or the mesh file of
    /// `mesh.initial`, exactly as `spheroid run` makes it.
    #[new]
    #[pyo3(signature = (config=None, *, threads=1, progress=None))]
    fn new(
        py: Python<'_>,
        config: Option<PyConfig>,
        threads: usize,
        progress: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let cfg = config.map_or_else(Config::default, |c| c.inner);
        let progress = progress_object(py, progress, false, "× 10⁻³ τ relaxed")?;
        Self::begin(py, cfg, threads, progress)
    }

    /// A simulation that starts from the mesh file at `path` (`.vt3d` or
    /// `.vtu`), as `--set mesh.initial=PATH` does.
    #[staticmethod]
    #[pyo3(signature = (path, config=None, *, threads=1))]
    fn from_mesh(
        py: Python<'_>,
        path: PathBuf,
        config: Option<PyConfig>,
        threads: usize,
    ) -> PyResult<Self> {
        let cfg = config.map_or_else(Config::default, |c| c.inner);
        let abs = std::path::absolute(&path).unwrap_or(path);
        let cfg = cfg
            .with_value(
                "mesh.initial",
                toml::Value::String(abs.display().to_string()),
                ORIGIN,
            )
            .map_err(config_error)?;
        Self::begin(py, cfg, threads, None)
    }

    /// A simulation from the bytes of [`checkpoint`], or of a run folder's
    /// `checkpoint.cbor`: it goes on exactly as the simulation it was taken of.
    #[staticmethod]
    #[pyo3(signature = (data, *, threads=1))]
    fn restore(py: Python<'_>, data: &[u8], threads: usize) -> PyResult<Self> {
        let state = py.detach(|| {
            guard(|| {
                RunState::from_checkpoint_bytes(data, Path::new("checkpoint bytes"))
                    .map_err(checkpoint_error)
            })
        })?;
        Ok(PySimulation {
            state,
            pool: pool(threads)?,
            threads,
            start: serde_json::Value::Null,
            damaged: None,
            folder: None,
        })
    }

    /// The whole state as bytes (those of a run folder's `checkpoint.cbor`).
    fn checkpoint<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        self.usable()?;
        let state = &mut self.state;
        let bytes =
            py.detach(|| guard(|| state.checkpoint_bytes().map_err(PyRuntimeError::new_err)))?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// `n` steps of the model, with the GIL released. Ctrl-C stops after the
    /// step under way (`KeyboardInterrupt`); the state is then at that
    /// step's end and usable. A failing step raises `SimulationError`.
    #[pyo3(signature = (n=1))]
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        self.usable()?;
        let params = self.params();
        let threads = self.threads;
        let (pool, state) = (&self.pool, &mut self.state);
        let (res, interrupt) = drive(py, pool, None, |ctl| {
            state.sim.set_parallel(threads > 1);
            for _ in 0..n {
                state
                    .sim
                    .step(&params)
                    .map_err(|e| SimulationError::new_err(e.to_string()))?;
                if ctl.stopped() {
                    break;
                }
            }
            Ok(())
        });
        let res = res.and(interrupt.map_or(Ok(()), Err));
        if let Err(e) = &res {
            if e.is_instance_of::<SimulationError>(py) || e.is_instance_of::<PyRuntimeError>(py) {
                self.damaged = Some(e.to_string());
            }
        }
        res
    }

    /// Run until `target_cells` or `t_max` (default: the configuration's
    /// `run.target_cells` and `run.t_max`, which these replace), by the run
    /// loop of `spheroid run`: a row of the time series and a snapshot every
    /// `run.output_every`, a checkpoint every `run.checkpoint_every`, the
    /// final files at the end. They go to the folder `out` (new or empty, or
    /// the folder of this simulation's previous `run`), or to a temporary
    /// folder removed afterwards. Returns the summary (`summary.json`).
    /// Ctrl-C stops after the step under way (`KeyboardInterrupt`): the state
    /// is at that step's end and usable, and `run` again goes on exactly.
    #[pyo3(signature = (target_cells=None, t_max=None, *, progress=None, out=None))]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        target_cells: Option<usize>,
        t_max: Option<f64>,
        progress: Option<&Bound<'py, PyAny>>,
        out: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.usable()?;
        let mut cfg = self.state.config.clone();
        if let Some(n) = target_cells {
            cfg = cfg
                .with_value("run.target_cells", toml::Value::Integer(n as i64), "run()")
                .map_err(config_error)?;
        }
        if let Some(t) = t_max {
            cfg = cfg
                .with_value("run.t_max", toml::Value::Float(t), "run()")
                .map_err(config_error)?;
        }
        let progress = progress_object(py, progress, true, "cells")?;
        let temp;
        let dir = match &out {
            Some(p) => std::path::absolute(p).unwrap_or_else(|_| p.clone()),
            None => {
                temp = tempfile::tempdir().map_err(|e| {
                    os_error(e.kind(), format!("cannot make a temporary run folder: {e}"))
                })?;
                temp.path().to_path_buf()
            }
        };
        let again = self.folder.as_deref() == Some(dir.as_path());
        let io = |e: std::io::Error, what: &Path| {
            os_error(e.kind(), format!("{}: cannot write: {e}", what.display()))
        };
        if !again {
            let empty = std::fs::read_dir(&dir).map_or(true, |mut d| d.next().is_none());
            if !empty || (dir.exists() && !dir.is_dir()) {
                return Err(PyValueError::new_err(format!(
                    "{}: already exists and is not an empty folder (choose another out)",
                    dir.display()
                )));
            }
            std::fs::create_dir_all(dir.join("snapshots")).map_err(|e| io(e, &dir))?;
        }
        let _lock = spheroid::io::lock::RunLock::acquire(&dir).map_err(|e| match &e {
            spheroid::io::lock::LockError::Held { .. } => PyValueError::new_err(e.to_string()),
            spheroid::io::lock::LockError::Io { source, .. } => {
                os_error(source.kind(), e.to_string())
            }
        })?;
        self.state.config = cfg;
        let folder = RunFolder::new(&dir);
        if !again {
            folder
                .write("config.toml", self.state.config.to_toml_string().as_bytes())
                .map_err(|e| io(e, &folder.path("config.toml")))?;
            if !self.start.is_null() {
                spheroid::start::write_record(&folder, &self.start)
                    .map_err(|e| io(e, &folder.path(spheroid::start::START_FILE)))?;
            }
        }
        self.folder = out.is_some().then(|| dir.clone());
        let threads = self.threads;
        let target = self.state.config.run.target_cells as u64;
        let t_max = self.state.config.run.t_max;
        let (pool, state) = (&self.pool, &mut self.state);
        let mut tick = 0u32;
        let (res, interrupt) = drive(py, pool, progress.as_ref(), |ctl| {
            state.sim.set_parallel(threads > 1);
            Ok(state.execute_until(&folder, |s| {
                tick = tick.wrapping_add(1);
                if tick.is_multiple_of(64) {
                    let tt = s.sim.tissue.time;
                    let msg = format!("t = {tt:.2}, {} divisions", s.sim.counters.divisions);
                    // By cells, or by time when a time limit is set.
                    match t_max {
                        Some(t_max) => ctl.report((1000.0 * tt / t_max) as u64, 1000, msg),
                        None => ctl.report(s.sim.tissue.mesh.n_cells() as u64, target, msg),
                    }
                }
                if ctl.stopped() {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            }))
        });
        let res = res?;
        let msg = match &res {
            Ok(true) => format!(
                "finished: {} cells at t = {:.3}",
                self.state.sim.tissue.mesh.n_cells(),
                self.state.sim.tissue.time
            ),
            _ => "stopped".to_string(),
        };
        close(py, progress.as_ref(), &msg);
        res.map_err(run_error)?;
        if let Some(e) = interrupt {
            return Err(e);
        }
        json_to_py(py, &self.state.summary())
    }

    /// Simulated time.
    #[getter]
    fn t(&self) -> f64 {
        self.state.sim.tissue.time
    }
    #[getter]
    fn n_cells(&self) -> usize {
        self.mesh().n_cells()
    }
    #[getter]
    fn n_vertices(&self) -> usize {
        self.mesh().n_vertices()
    }
    #[getter]
    fn n_faces(&self) -> usize {
        self.mesh().n_faces()
    }
    #[getter]
    fn n_edges(&self) -> usize {
        self.mesh().n_edges()
    }
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }
    /// The event counters: steps, divisions, postponed divisions, I→H, H→I,
    /// rejected transitions, step retries.
    #[getter]
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.state.sim.counters;
        let d = PyDict::new(py);
        d.set_item("steps", c.steps)?;
        d.set_item("divisions", c.divisions)?;
        d.set_item("postponed_divisions", c.postponed_divisions)?;
        d.set_item("i_to_h", c.i_to_h)?;
        d.set_item("h_to_i", c.h_to_i)?;
        d.set_item("rejected_transitions", c.rejected_transitions)?;
        d.set_item("step_retries", c.step_retries)?;
        Ok(d)
    }
    /// A copy of the simulation's configuration.
    #[getter]
    fn config(&self) -> PyConfig {
        PyConfig {
            inner: self.state.config.clone(),
        }
    }
    /// What `summary.json` would say of the current state.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.state.summary())
    }
    /// `start.json` of the start (`None` after `restore`).
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.start)
    }
    /// The rows of the time series the runs recorded (the columns of
    /// `timeseries.csv`), as arrays.
    fn _timeseries<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rows = &self.state.rows;
        let d = PyDict::new(py);
        macro_rules! col {
            ($name:expr, $f:expr) => {
                d.set_item($name, PyArray1::from_vec(py, rows.iter().map($f).collect()))?;
            };
        }
        col!("t", |r| r.t);
        col!("cells", |r| r.cells as i64);
        col!("living", |r| r.living as i64);
        col!("necrotic", |r| r.necrotic as i64);
        col!("volume", |r| r.volume);
        col!("area", |r| r.area);
        col!("v", |r| r.v);
        col!("S", |r| r.s);
        col!("energy", |r| r.energy);
        col!("divisions", |r| r.divisions as i64);
        col!("i_to_h", |r| r.i_to_h as i64);
        col!("h_to_i", |r| r.h_to_i as i64);
        col!("steps", |r| r.steps as i64);
        let layers: Vec<String> = rows
            .iter()
            .map(|r| {
                r.layer_census
                    .iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(";")
            })
            .collect();
        d.set_item("layers", PyList::new(py, layers)?)?;
        col!("S6_mean", |r| r.s_mean);
        col!("S6_std", |r| r.s_std);
        Ok(d)
    }

    /// The time series the runs recorded (the columns of `timeseries.csv`):
    /// a pandas DataFrame when pandas is installed, else a dict of arrays.
    #[getter]
    fn timeseries<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        helper(py, "_tables", "frame")?.call1((self._timeseries(py)?,))
    }

    /// The tissue as a PyVista `UnstructuredGrid` of polyhedra with the
    /// cells' data (needs pyvista).
    fn to_pyvista<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        helper(slf.py(), "_pyvista", "to_pyvista")?.call1((slf,))
    }

    /// The cells' data of a snapshot (`layer`, `necrotic`, `volume`,
    /// `target_volume`, `growing`), as arrays.
    #[getter]
    fn cell_data<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = &self.state.sim.tissue;
        let d = PyDict::new(py);
        for (name, v) in spheroid::run::cell_data(t, self.state.config.proliferation.lambda) {
            d.set_item(name, cell_values(py, &v))?;
        }
        Ok(d)
    }

    // --- arrays ---

    /// Vertex positions, `(n_vertices, 3)` (a copy).
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vertices_array(py, self.mesh())
    }
    /// Move the vertices to `positions` (`(n_vertices, 3)`, finite); refused
    /// with `ValueError`, the state unchanged, if a cell's volume would not
    /// stay positive.
    fn set_vertices(&mut self, positions: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        self.usable()?;
        let a = positions.as_array();
        let n = self.mesh().n_vertices();
        if a.shape() != [n, 3] {
            return Err(PyValueError::new_err(format!(
                "set_vertices: expected an array of shape ({n}, 3), got {:?}",
                a.shape()
            )));
        }
        if let Some((k, _)) = a
            .rows()
            .into_iter()
            .enumerate()
            .find(|(_, r)| !r.iter().all(|x| x.is_finite()))
        {
            return Err(PyValueError::new_err(format!(
                "set_vertices: row {k} is not finite"
            )));
        }
        guard(|| {
            let mesh = &mut self.state.sim.tissue.mesh;
            let live: Vec<_> = mesh.vertices().collect();
            let old: Vec<Vec3> = live.iter().map(|&v| mesh.pos(v)).collect();
            for (k, &v) in live.iter().enumerate() {
                mesh.set_pos(v, Vec3::new(a[[k, 0]], a[[k, 1]], a[[k, 2]]));
            }
            if let Err(e) = self.state.sim.check_start() {
                let mesh = &mut self.state.sim.tissue.mesh;
                for (k, &v) in live.iter().enumerate() {
                    mesh.set_pos(v, old[k]);
                }
                return Err(PyValueError::new_err(format!("set_vertices: refused, {e}")));
            }
            Ok(())
        })
    }
    /// `(face_offsets, face_vertices, face_regions)` in one pass.
    fn faces<'py>(&self, py: Python<'py>) -> PyResult<FaceArrays<'py>> {
        Ok(faces_arrays(py, self.mesh()))
    }
    /// Edge ends `(n_edges, 2)`, tail then head.
    #[getter]
    fn edges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        edges_array(py, self.mesh())
    }
    /// Active line tension of each edge (rows of `edges`).
    #[getter]
    fn edge_tensions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let t = &self.state.sim.tissue;
        PyArray1::from_vec(
            py,
            t.mesh.edges().map(|e| t.edge_tension[e.idx()]).collect(),
        )
    }
    /// Tension class of each face: 0 exterior (`Γ`), 1 living–necrotic
    /// (`Γ_LNI`), 2 bulk.
    #[getter]
    fn face_classes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i8>> {
        use spheroid::tissue::FaceClass;
        let t = &self.state.sim.tissue;
        PyArray1::from_vec(
            py,
            t.mesh
                .faces()
                .map(|f| match t.face_class[f.idx()] {
                    FaceClass::Exterior => 0,
                    FaceClass::LivingNecrotic => 1,
                    FaceClass::Bulk => 2,
                })
                .collect(),
        )
    }
    /// Cell volumes.
    #[getter]
    fn cell_volumes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = guard(|| Ok(spheroid::geometry::cell_volumes(self.mesh())))?;
        Ok(cells_array(py, self.mesh(), &v))
    }
    /// Preferred volumes `V0`.
    #[getter]
    fn preferred_volumes(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        let t = &self.state.sim.tissue;
        self.per_cell(py, |i| t.target_volume[i])
    }
    /// Each cell's layer (1 at the surface; 0: not reached from it).
    #[getter]
    fn layers(&self, py: Python<'_>) -> Py<PyArray1<i64>> {
        let t = &self.state.sim.tissue;
        self.per_cell(py, |i| t.layer[i].depth().map_or(0, i64::from))
    }
    /// Whether each cell lives (layer ≤ λ); the others are necrotic.
    #[getter]
    fn living(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        let t = &self.state.sim.tissue;
        let lambda = self.state.config.proliferation.lambda;
        self.per_cell(py, |i| {
            spheroid::biology::proliferation::is_living(t.layer[i], lambda)
        })
    }
    /// Whether each cell is growing.
    #[getter]
    fn growing(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        let t = &self.state.sim.tissue;
        self.per_cell(py, |i| t.growing[i])
    }

    // --- measures ---

    fn reduced_volume(&self) -> f64 {
        spheroid::analysis::reduced_volume(self.mesh())
    }
    #[pyo3(signature = (normal=None, sections=false))]
    fn reduced_perimeter<'py>(
        &self,
        py: Python<'py>,
        normal: Option<[f64; 3]>,
        sections: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = normal.map_or_else(|| self.state.config.analysis.unit_section_normal(), vec3);
        guard(|| reduced_perimeter(py, self.mesh(), n, sections))
    }
    fn side_histogram<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        side_histogram(py, self.mesh())
    }
    #[pyo3(signature = (normal=None, point=None))]
    fn cross_section<'py>(
        &self,
        py: Python<'py>,
        normal: Option<[f64; 3]>,
        point: Option<[f64; 3]>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = normal.map_or_else(|| self.state.config.analysis.unit_section_normal(), vec3);
        guard(|| cross_section(py, self.mesh(), n, point.map(vec3)))
    }
    /// The energy now: `area`, `volume`, `line` terms and `total`.
    fn energy<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.params();
        let e = guard(|| Ok(self.state.sim.energy(&p)))?;
        let d = PyDict::new(py);
        d.set_item("area", e.area)?;
        d.set_item("volume", e.volume)?;
        d.set_item("line", e.line)?;
        d.set_item("total", e.total())?;
        Ok(d)
    }
    /// The force on each vertex now, `(n_vertices, 3)` (as `spheroid forces`).
    fn forces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p = self.params();
        let t = &self.state.sim.tissue;
        let f = guard(|| {
            let mut mech = spheroid::energy::Mechanics::new();
            mech.prepare(t, &p.energy);
            let mut f = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
            mech.forces(t, &p.energy, &mut f);
            Ok(f)
        })?;
        Ok(points_array(
            py,
            t.mesh.n_vertices(),
            t.mesh.vertices().map(|v| f[v.idx()]),
        ))
    }
    /// Write the tissue: `.vt3d`, or `.vtu` with the cells' data of a snapshot.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let t = &self.state.sim.tissue;
        let data = spheroid::run::cell_data(t, self.state.config.proliferation.lambda);
        py.detach(|| guard(|| save_mesh(&t.mesh, &data, &path)))
    }
}

// ----- run folders ----------------------------------------------------------------------

/// The `(time, file)` entries of a run's `snapshots.pvd`.
#[pyfunction]
fn read_pvd(path: PathBuf) -> PyResult<Vec<(f64, String)>> {
    guard(|| spheroid::io::output::read_pvd(&path).map_err(input_error))
}

#[pymodule]
fn _spheroid(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyConfig>()?;
    m.add_class::<PySimulation>()?;
    m.add_class::<PyMesh>()?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add_function(wrap_pyfunction!(study::collect, m)?)?;
    m.add_function(wrap_pyfunction!(study::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(read_pvd, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
