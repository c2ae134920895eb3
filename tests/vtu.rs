//! VTU output and input: round trips, files VTK itself wrote, malformed files,
//! and (when Python's `vtk` package is importable) an independent reader check.

use spheroid::geometry::cell_volume;
use spheroid::io::vtu::{self, CellValues, Encoding};
use spheroid::io::InputError;
use spheroid::mesh::{validate, Mesh, Vec3};
use std::path::{Path, PathBuf};
use std::process::Command;

use spheroid::testkit::fixture50_mesh as aggregate;

fn vtk_fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/vtk")
        .join(name)
}

fn volumes(m: &Mesh) -> Vec<f64> {
    m.cells().map(|c| cell_volume(m, c)).collect()
}

/// A block of `n.0 × n.1 × n.2` unit cubes mapped by `x ↦ a x` (planar faces).
fn cube_block(n: (usize, usize, usize), a: nalgebra::Matrix3<f64>) -> Mesh {
    let (nx, ny, nz) = n;
    let vid = |i: usize, j: usize, k: usize| i + (nx + 1) * (j + (ny + 1) * k);
    let mut pos = Vec::new();
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                pos.push(a * Vec3::new(i as f64, j as f64, k as f64));
            }
        }
    }
    let mut faces: Vec<(Vec<usize>, usize, Option<usize>)> = Vec::new();
    let mut seen = std::collections::BTreeMap::new();
    let mut cell = 0;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let c = |di, dj, dk| vid(i + di, j + dj, k + dk);
                let loops = [
                    vec![c(0, 0, 0), c(0, 1, 0), c(1, 1, 0), c(1, 0, 0)],
                    vec![c(0, 0, 1), c(1, 0, 1), c(1, 1, 1), c(0, 1, 1)],
                    vec![c(0, 0, 0), c(1, 0, 0), c(1, 0, 1), c(0, 0, 1)],
                    vec![c(1, 0, 0), c(1, 1, 0), c(1, 1, 1), c(1, 0, 1)],
                    vec![c(1, 1, 0), c(0, 1, 0), c(0, 1, 1), c(1, 1, 1)],
                    vec![c(0, 1, 0), c(0, 0, 0), c(0, 0, 1), c(0, 1, 1)],
                ];
                for l in loops {
                    let mut key = l.clone();
                    key.sort();
                    match seen.get(&key) {
                        Some(&f) => {
                            let entry: &mut (Vec<usize>, usize, Option<usize>) = &mut faces[f];
                            entry.2 = Some(cell);
                        }
                        None => {
                            seen.insert(key, faces.len());
                            faces.push((l, cell, None));
                        }
                    }
                }
                cell += 1;
            }
        }
    }
    Mesh::from_polygons(pos, &faces, cell).unwrap()
}

#[test]
fn aggregate_round_trip_keeps_counts_and_volumes() {
    let m = aggregate();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.vtu");
    let vols = volumes(&m);
    let layer: Vec<u32> = m.cells().map(|c| 1 + m.is_surface_cell(c) as u32).collect();
    let necrotic: Vec<bool> = m.cells().map(|c| !m.is_surface_cell(c)).collect();
    vtu::write(
        &m,
        &[
            ("volume", vols.clone().into()),
            ("layer", layer.clone().into()),
            ("necrotic", necrotic.clone().into()),
        ],
        &path,
    )
    .unwrap();
    let (r, data) = vtu::read_with(&path, Some(Default::default())).unwrap();
    validate(&r).unwrap();
    assert_eq!(
        (r.n_vertices(), r.n_edges(), r.n_faces(), r.n_cells()),
        (m.n_vertices(), m.n_edges(), m.n_faces(), m.n_cells())
    );
    let ext = |m: &Mesh| m.faces().filter(|&f| m.is_exterior_face(f)).count();
    assert_eq!(ext(&r), ext(&m));
    let rv = volumes(&r);
    for (k, (a, b)) in vols.iter().zip(&rv).enumerate() {
        assert!((a - b).abs() < 1e-12, "cell {k}: {a} vs {b}");
    }
    // Positions come back bit for bit.
    for (v, w) in m.vertices().zip(r.vertices()) {
        assert_eq!(m.pos(v), r.pos(w));
    }
    let names: Vec<&str> = data.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["cell_id", "volume", "layer", "necrotic"]);
    assert_eq!(data[1].1, CellValues::Float64(vols));
    assert_eq!(data[2].1, CellValues::from(layer));
    assert_eq!(data[3].1, CellValues::from(necrotic));
    let ids: Vec<i64> = m.cells().map(|c| c.idx() as i64).collect();
    assert_eq!(data[0].1, CellValues::Int64(ids));
    // The plain reader validates too.
    let r2 = vtu::read(&path).unwrap();
    assert_eq!(r2.n_cells(), 50);
}

#[test]
fn every_encoding_round_trips_exactly() {
    let m = aggregate();
    let vols = volumes(&m);
    let layer: Vec<u32> = m.cells().map(|c| 1 + m.is_surface_cell(c) as u32).collect();
    let data = [
        ("volume", CellValues::from(vols.clone())),
        ("layer", layer.into()),
    ];
    let mut sizes = Vec::new();
    for enc in [Encoding::Ascii, Encoding::Binary, Encoding::Zlib] {
        let bytes = vtu::to_bytes(&m, &data, enc).unwrap();
        sizes.push(bytes.len());
        let (r, back) = vtu::parse_with(&bytes, Path::new("x.vtu"), Some(Default::default()))
            .unwrap_or_else(|e| panic!("{enc:?}: {e}"));
        assert_eq!(r.n_faces(), m.n_faces(), "{enc:?}");
        for (v, w) in m.vertices().zip(r.vertices()) {
            assert_eq!(m.pos(v), r.pos(w), "{enc:?}");
        }
        for (a, b) in vols.iter().zip(volumes(&r)) {
            assert!((a - b).abs() < 1e-12, "{enc:?}");
        }
        assert_eq!(back[1].1, data[0].1, "{enc:?}");
        assert_eq!(back[2].1, data[1].1, "{enc:?}");
    }
    eprintln!(
        "fixture VTU bytes: ascii {}, binary {}, zlib {}",
        sizes[0], sizes[1], sizes[2]
    );
    assert!(sizes[2] < sizes[1] && sizes[1] < sizes[0], "{sizes:?}");
}

#[test]
fn dead_vertex_slots_are_not_written() {
    let mut m = aggregate();
    // A dead slot (capacity 233, the fixture's 232 live): only live vertices
    // become points.
    assert_eq!(m.n_vertices(), 232);
    let extra = m.add_vertex(Vec3::new(100.0, 0.0, 0.0));
    m.remove_vertex(extra);
    assert_eq!(m.vertex_capacity(), 233);
    let text = vtu::to_string(&m, &[]).unwrap();
    assert!(text.contains("NumberOfPoints=\"232\""));
    assert!(text.contains("NumberOfCells=\"50\""));
    assert!(!text.contains("100.0 0.0 0.0"));
}

#[test]
fn bad_cell_arrays_are_refused() {
    let m = aggregate();
    let e = vtu::to_string(&m, &[("volume", vec![1.0; 3].into())]).unwrap_err();
    assert!(e.to_string().contains("'volume' has 3 entries"), "{e}");
    let e = vtu::to_string(&m, &[("cell_id", vec![1.0; 50].into())]).unwrap_err();
    assert!(e.to_string().contains("cell_id"), "{e}");
}

#[test]
fn pvd_lists_the_snapshots() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("snapshots.pvd");
    vtu::write_pvd(
        &p,
        &[
            (0.0, "snapshots/s_000.vtu".into()),
            (10.5, "snapshots/a&b.vtu".into()),
        ],
    )
    .unwrap();
    let s = std::fs::read_to_string(&p).unwrap();
    assert!(s.contains("<VTKFile type=\"Collection\""));
    assert!(s.contains("timestep=\"0.0\" group=\"\" part=\"0\" file=\"snapshots/s_000.vtu\""));
    assert!(s.contains("timestep=\"10.5\" group=\"\" part=\"0\" file=\"snapshots/a&amp;b.vtu\""));
}

#[test]
fn reads_every_mode_that_vtk_writes() {
    for name in [
        "two_cubes_ascii.vtu",
        "two_cubes_binary.vtu",
        "two_cubes_binary_u64.vtu",
        "two_cubes_appended_raw.vtu",
        "two_cubes_appended_base64.vtu",
        "two_cubes_zlib.vtu",
        "two_cubes_zlib_binary.vtu",
        "two_cubes_zlib_appended_base64.vtu",
        "two_cubes_zlib_blocks64.vtu",
    ] {
        let (m, data) = vtu::read_with(&vtk_fixture(name), None).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            (m.n_vertices(), m.n_edges(), m.n_faces(), m.n_cells()),
            (12, 20, 11, 2),
            "{name}"
        );
        let shared: Vec<_> = m.faces().filter(|&f| m.face_cells(f).len() == 2).collect();
        assert_eq!(shared.len(), 1, "{name}");
        for v in volumes(&m) {
            assert!((v - 1.0).abs() < 1e-12, "{name}: volume {v}");
        }
        let label = data
            .iter()
            .find(|(n, _)| n == "label")
            .expect("label array");
        assert_eq!(label.1, CellValues::Float64(vec![0.5, 1.5]), "{name}");
    }
}

#[test]
fn other_compressors_give_a_clear_error() {
    let p = vtk_fixture("two_cubes_lz4.vtu");
    let e = vtu::read_with(&p, None).unwrap_err().to_string();
    assert!(
        e.contains("two_cubes_lz4.vtu") && e.contains("vtkLZ4DataCompressor"),
        "{e}"
    );
}

#[test]
fn corrupt_zlib_data_is_an_error() {
    let mut b = std::fs::read(vtk_fixture("two_cubes_zlib.vtu")).unwrap();
    let tag = b
        .windows(15)
        .position(|w| w == b"encoding=\"raw\">")
        .unwrap();
    let data = tag + b[tag..].iter().position(|&c| c == b'_').unwrap() + 1;
    // The first block is the cell array `label` (2 doubles): a 16-byte header
    // (1 block of 16 bytes, compressed to 18), then its zlib stream. Corrupt the stream.
    assert_eq!(
        &b[data..data + 16],
        &[1, 0, 0, 0, 0, 128, 0, 0, 16, 0, 0, 0, 18, 0, 0, 0]
    );
    for x in &mut b[data + 18..data + 30] {
        *x ^= 0x5a;
    }
    let e = read_text(&b).unwrap_err().to_string();
    assert!(e.contains("label") && e.contains("zlib block 0"), "{e}");
}

/// A valid VTU text of two cubes in the classic encoding, to corrupt.
fn two_cubes_text() -> String {
    let m = cube_block((2, 1, 1), nalgebra::Matrix3::identity());
    vtu::to_string(&m, &[("x", vec![1.0, 2.0].into())]).unwrap()
}

fn read_text(text: &[u8]) -> Result<Mesh, InputError> {
    // Parse in memory (writing thousands of files is slow here); errors still name "the file".
    let r = vtu::parse_with(text, Path::new("bad.vtu"), None).map(|(m, _)| m);
    if let Err(e) = &r {
        assert!(
            e.to_string().contains("bad.vtu"),
            "error does not name the file: {e}"
        );
    }
    r
}

#[test]
fn the_corruption_base_is_valid() {
    let m = read_text(two_cubes_text().as_bytes()).unwrap();
    assert_eq!(m.n_cells(), 2);
    assert_eq!(m.n_faces(), 11);
}

#[test]
fn malformed_files_give_errors_that_say_what_is_wrong() {
    let good = two_cubes_text();
    let faces_line = good
        .lines()
        .skip_while(|l| !l.contains("Name=\"faces\""))
        .nth(1)
        .unwrap()
        .to_string();
    let cases: Vec<(String, &str)> = vec![
        ("not xml at all".into(), "XML"),
        (String::new(), "no root element"),
        (good.replace("</VTKFile>", ""), "never closed"),
        (
            good.replace("UnstructuredGrid\" version", "PolyData\" version"),
            "not 'UnstructuredGrid'",
        ),
        (
            good.replace("NumberOfPoints=\"12\"", "NumberOfPoints=\"13\""),
            "NumberOfPoints",
        ),
        (
            good.replace("NumberOfCells=\"2\"", "NumberOfCells=\"3\""),
            "entries",
        ),
        (
            good.replacen("\n        42 42", "\n        42 12", 1),
            "VTK type 12",
        ),
        (good.replacen("1.0 0.0 0.0", "1.0 nan 0.0", 1), "non-finite"),
        (
            good.replacen("1.0 0.0 0.0", "1.0 zero 0.0", 1),
            "not a number",
        ),
        (
            good.replace("Name=\"faces\"", "Name=\"fences\""),
            "no polyhedron face arrays",
        ),
        (
            good.replace("Name=\"faceoffsets\"", "Name=\"foo\""),
            "without 'faceoffsets'",
        ),
        (
            good.replace(&faces_line, &faces_line.replacen(" 4 ", " 99 ", 1)),
            "cell 0",
        ),
        (
            good.replace(&faces_line, &faces_line.replacen(" 0 ", " 77 ", 1)),
            "out of range",
        ),
        (
            // Reverse one loop of the shared face's second occurrence: same direction.
            good.replace(" 4 1 4 10 7", " 4 7 10 4 1"),
            "same direction",
        ),
        (
            good.replace(
                "type=\"Int32\" Name=\"faces\"",
                "type=\"Float64\" Name=\"faces\"",
            ),
            "integer type",
        ),
        (
            good.replace("format=\"ascii\">", "format=\"binary\">"),
            "base64",
        ),
        (
            good.replace("format=\"ascii\">", "format=\"appended\">"),
            "no AppendedData",
        ),
    ];
    for (k, (text, expect)) in cases.iter().enumerate() {
        assert_ne!(text, &good, "case {k} does not change the file");
        match read_text(text.as_bytes()) {
            Ok(_) => panic!("case {k}: accepted a malformed file (expected '{expect}')"),
            Err(e) => {
                eprintln!("case {k}: {e}");
                assert!(
                    e.to_string().contains(expect),
                    "case {k}: '{e}' lacks '{expect}'"
                );
            }
        }
    }
    // Unknown extra arrays are ignored.
    let extra = good.replace(
        "<Cells>",
        "<Cells><DataArray type=\"Int64\" Name=\"extra\">1</DataArray>",
    );
    read_text(extra.as_bytes()).unwrap();
}

#[test]
fn every_truncation_is_an_error_not_a_panic() {
    let good = two_cubes_text();
    let b = good.as_bytes();
    let body = good.rfind("</VTKFile>").unwrap();
    for cut in (0..body).step_by(7) {
        assert!(read_text(&b[..cut]).is_err(), "cut at {cut} accepted");
    }
    // Binary files too: every truncation of VTK's appended files fails cleanly.
    for name in [
        "two_cubes_appended_raw.vtu",
        "two_cubes_zlib.vtu",
        "two_cubes_zlib_blocks64.vtu",
    ] {
        let raw = std::fs::read(vtk_fixture(name)).unwrap();
        for cut in (0..raw.len() - 30).step_by(3) {
            assert!(
                read_text(&raw[..cut]).is_err(),
                "{name} cut at {cut} accepted"
            );
        }
    }
}

#[test]
fn random_byte_damage_never_panics() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let mut files = vec![two_cubes_text().into_bytes()];
    for name in [
        "two_cubes_binary.vtu",
        "two_cubes_appended_base64.vtu",
        "two_cubes_zlib_blocks64.vtu",
    ] {
        files.push(std::fs::read(vtk_fixture(name)).unwrap());
    }
    let mut rejected = 0;
    for round in 0..3000 {
        let mut b = files[round % files.len()].clone();
        for _ in 0..rng.random_range(1..4) {
            let i = rng.random_range(0..b.len());
            b[i] = match rng.random_range(0..4) {
                0 => rng.random(),
                1 => b'9',
                2 => b'"',
                _ => b' ',
            };
        }
        // Must return (Ok or Err), never panic; an error names the file.
        if read_text(&b).is_err() {
            rejected += 1;
        }
    }
    eprintln!("{rejected} of 3000 damaged files rejected");
    assert!(
        rejected > 100,
        "only {rejected} of 3000 damaged files rejected"
    );
}

#[test]
fn validation_errors_name_the_problem() {
    // Two cubes are not a valid tissue (vertices of degree 3 and 4 faces per cell
    // on the exterior): the validating reader says so.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cubes.vtu");
    std::fs::write(&p, two_cubes_text()).unwrap();
    let e = vtu::read(&p).unwrap_err().to_string();
    assert!(
        e.contains("cubes.vtu") && e.contains("invalid tissue"),
        "{e}"
    );
}

// ----- independent check with VTK itself -------------------------------------------------

fn python_vtk() -> Option<&'static str> {
    let ok = Command::new("python3")
        .args(["-c", "import vtk"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    ok.then_some("python3")
}

struct VtkCell {
    fan_volume: f64,
    vtk_volume: f64,
    validity: u32,
}

fn run_vtk_check(py: &str, path: &Path) -> Vec<VtkCell> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent_vtu_check.py");
    let out = Command::new(py).arg(script).arg(path).output().unwrap();
    assert!(
        out.status.success(),
        "independent check failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut cells = Vec::new();
    let mut n = None;
    for line in text.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        match f.first() {
            Some(&"cells") => n = Some(f[1].parse::<usize>().unwrap()),
            Some(&"cell") => {
                assert_eq!(f[1].parse::<usize>().unwrap(), cells.len());
                assert_eq!(f[2], "42", "VTK sees cell {} as type {}", f[1], f[2]);
                cells.push(VtkCell {
                    fan_volume: f[3].parse().unwrap(),
                    vtk_volume: f[4].parse().unwrap(),
                    validity: f[5].parse().unwrap(),
                });
            }
            _ => {}
        }
    }
    assert_eq!(n, Some(cells.len()));
    cells
}

#[test]
fn vtk_reads_the_aggregate_with_the_same_cells_and_volumes() {
    let Some(py) = python_vtk() else {
        eprintln!("SKIPPED: python3 with the `vtk` package is not available (pip install vtk)");
        return;
    };
    let m = aggregate();
    let dir = tempfile::tempdir().unwrap();
    for enc in [Encoding::Ascii, Encoding::Binary, Encoding::Zlib] {
        let path = dir.path().join(format!("a_{enc:?}.vtu"));
        vtu::write_with(&m, &[], &path, enc).unwrap();
        let cells = run_vtk_check(py, &path);
        assert_eq!(cells.len(), m.n_cells(), "{enc:?}");
        for (k, (ours, vtk)) in volumes(&m).iter().zip(&cells).enumerate() {
            assert!(
                (ours - vtk.fan_volume).abs() < 1e-9,
                "{enc:?} cell {k}: {ours} vs VTK-parsed {}",
                vtk.fan_volume
            );
            // Bit 32 of vtkCellValidator: faces oriented incorrectly.
            assert_eq!(
                vtk.validity & 32,
                0,
                "cell {k}: VTK says its faces are misoriented"
            );
        }
    }
}

#[test]
fn vtk_computes_the_same_volumes_for_planar_polyhedra() {
    let Some(py) = python_vtk() else {
        eprintln!("SKIPPED: python3 with the `vtk` package is not available (pip install vtk)");
        return;
    };
    // A sheared, stretched block: faces stay planar, every cell has volume det(A).
    let a = nalgebra::Matrix3::new(1.3, 0.2, 0.0, 0.1, 0.9, 0.3, 0.0, -0.2, 1.1);
    let m = cube_block((3, 2, 2), a);
    let det = a.determinant();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("block.vtu");
    vtu::write(&m, &[], &path).unwrap();
    let cells = run_vtk_check(py, &path);
    assert_eq!(cells.len(), 12);
    for (k, c) in cells.iter().enumerate() {
        assert!(
            (c.fan_volume - det).abs() < 1e-9,
            "cell {k}: {} vs {det}",
            c.fan_volume
        );
        assert!(
            (c.vtk_volume - det).abs() < 1e-9,
            "cell {k}: VTK {} vs {det}",
            c.vtk_volume
        );
        assert_eq!(c.validity & 32, 0, "cell {k}");
    }
}

#[test]
fn reads_back_the_aggregate_as_vtk_resaves_it() {
    let Some(py) = python_vtk() else {
        eprintln!("SKIPPED: python3 with the `vtk` package is not available (pip install vtk)");
        return;
    };
    let m = aggregate();
    let dir = tempfile::tempdir().unwrap();
    let (ours, theirs) = (dir.path().join("a.vtu"), dir.path().join("b.vtu"));
    vtu::write(&m, &[("volume", volumes(&m).into())], &ours).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent_vtu_check.py");
    let st = Command::new(py)
        .arg(script)
        .arg("--rewrite")
        .arg(&ours)
        .arg(&theirs)
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read(&theirs).unwrap();
    assert!(
        text.windows(17).any(|w| w == b"face_connectivity"),
        "VTK wrote the classic layout"
    );
    let (r, data) = vtu::read_with(&theirs, Some(Default::default())).unwrap();
    assert_eq!(
        (r.n_vertices(), r.n_edges(), r.n_faces(), r.n_cells()),
        (m.n_vertices(), m.n_edges(), m.n_faces(), m.n_cells())
    );
    for (k, (a, b)) in volumes(&m).iter().zip(volumes(&r)).enumerate() {
        assert!((a - b).abs() < 1e-12, "cell {k}: {a} vs {b}");
    }
    let vol = data.iter().find(|(n, _)| n == "volume").unwrap();
    assert_eq!(vol.1, CellValues::Float64(volumes(&m)));
}
