//! The project's 50-cell fixture (`tests/data/relaxed50.vt3d`): what it is,
//! and that its documented command still makes it.
use spheroid::geometry::cell_volume;
use spheroid::io::vt3d;
use spheroid::mesh::validate;
use std::path::Path;
use std::process::Command;

fn path() -> &'static Path {
    Path::new(spheroid::testkit::FIXTURE50)
}

#[test]
fn reads_the_fixture_aggregate() {
    let m = vt3d::read(path()).unwrap();
    assert_eq!(m.n_vertices(), 232);
    assert_eq!(m.n_edges(), 464);
    assert_eq!(m.n_faces(), 283);
    assert_eq!(m.n_cells(), 50);
    let surface: Vec<_> = m.cells().filter(|&c| m.is_surface_cell(c)).collect();
    assert_eq!(surface.len(), 45);
    for &c in &surface {
        assert_eq!(m.exterior_faces_of(c).count(), 1, "{c}");
    }
    validate(&m).unwrap();
    // At rest under uniform tensions: every volume a little below V0 = 1
    // (the pressure that balances the tensions), with the published
    // aggregate's narrow spread (0.968–0.988 there).
    for c in m.cells() {
        let v = cell_volume(&m, c);
        assert!((0.96..=0.99).contains(&v), "{c}: volume {v}");
    }
}

/// The fixture is what `spheroid init --cells 50 --seed 14` writes today:
/// a change to the generator, the relaxation or the forces' bits shows here
/// first (then re-make the fixture with that command and update the counts
/// that the tests derive from it).
#[test]
fn the_fixture_is_made_by_its_command() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("relaxed50.vt3d");
    let status = Command::new(env!("CARGO_BIN_EXE_spheroid"))
        .args(spheroid::testkit::FIXTURE50_COMMAND)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(status.status.success(), "{status:?}");
    let made = std::fs::read(&out).unwrap();
    let committed = std::fs::read(path()).unwrap();
    assert!(
        made == committed,
        "`spheroid {} --out tests/data/relaxed50.vt3d` no longer makes the committed fixture",
        spheroid::testkit::FIXTURE50_COMMAND.join(" ")
    );
}

/// Nothing in the sources, tests, benchmarks or examples reaches outside the
/// repository: no path into a neighbouring folder, no absolute path of the
/// machine it was written on.
#[test]
fn no_source_names_a_path_outside_the_repository() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    // Built from pieces so this file does not match itself.
    let needles = [
        format!("../{}", "shared"),
        format!("/{}/", "work"),
        format!("{}/", "/tmp"),
    ];
    let mut stack: Vec<_> = ["src", "tests", "benches", "examples"]
        .iter()
        .map(|d| root.join(d))
        .collect();
    let mut checked = 0;
    while let Some(p) = stack.pop() {
        if p.is_dir() {
            for e in std::fs::read_dir(&p).unwrap() {
                stack.push(e.unwrap().path());
            }
        } else if p.extension().is_some_and(|x| x == "rs") {
            let text = std::fs::read_to_string(&p).unwrap();
            for n in &needles {
                assert!(!text.contains(n.as_str()), "{} names `{n}`", p.display());
            }
            checked += 1;
        }
    }
    assert!(checked > 50, "only {checked} source files found");
}
