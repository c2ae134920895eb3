//! Hostile inputs: every file of `tests/data/hostile/` (see `make_corpus.py`
//! there) through the commands that read it. Each must give exit code 2 and
//! one line on stderr naming the file and the problem: no panic, no hang.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_spheroid");

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/hostile")
}

fn files(ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(corpus())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .filter(|p| {
            !p.file_stem()
                .unwrap()
                .to_string_lossy()
                .starts_with("valid")
        })
        .collect();
    v.sort();
    assert!(v.len() >= 4, "corpus for .{ext} missing");
    v
}

/// Run the program with a 30 s limit; returns (exit code, stderr).
fn spheroid(args: &[&std::ffi::OsStr]) -> (Option<i32>, String) {
    let mut child = Command::new(BIN)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t0.elapsed() > Duration::from_secs(30) {
            let _ = child.kill();
            panic!("spheroid {args:?} hangs");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Exit code 2 and one line naming `name` (and `problem`, if given).
fn refused(args: &[&std::ffi::OsStr], name: &str, problem: Option<&str>) {
    let (code, err) = spheroid(args);
    let what = format!("spheroid {args:?}");
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{what}: panic: {err}"
    );
    assert_eq!(code, Some(2), "{what}: exit code {code:?}: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{what}: not one line: {err}"
    );
    assert!(err.starts_with("error: "), "{what}: {err}");
    assert!(
        err.contains(name),
        "{what}: the message does not name {name}: {err}"
    );
    if let Some(p) = problem {
        assert!(
            err.contains(p),
            "{what}: the message does not say '{p}': {err}"
        );
    }
}

fn os(s: &str) -> &std::ffi::OsStr {
    std::ffi::OsStr::new(s)
}

/// The problem each file's message must name (where it is clear-cut).
fn problem(name: &str) -> Option<&'static str> {
    Some(match name {
        "huge_counts.vt3d" => "count",
        "nan_coordinate.vt3d" | "inf_coordinate.vt3d" => "not finite",
        "nan_coordinate.vtu" | "inf_coordinate.vtu" => "non-finite",
        "negative_index.vt3d" => "positive",
        "zero_index.vt3d" | "out_of_range_index.vt3d" => "out of range",
        "negative_index.vtu" | "out_of_range_index.vtu" => "out of range",
        "duplicate_face.vt3d" | "duplicate_face.vtu" => "twice",
        "wrong_type.vt3d" | "float_index.vt3d" => "not an integer",
        "wrong_type.vtu" => "not a number",
        "empty.vt3d" => "empty",
        "binary_garbage.vt3d" | "not_utf8.vt3d" => "UTF-8",
        "unknown_key.toml" => "unknown key 'mechanics.kapa_v'",
        "unknown_section.toml" => "unknown key",
        "wrong_type.toml" => "mesh.cells",
        "negative_cells.toml" => "mesh.cells",
        "zero_dt.toml" | "negative_dt.toml" | "inf_value.toml" => "integrator.dt",
        "nan_value.toml" => "mechanics.kappa_v",
        "bad_enum.toml" => "integrator.kind",
        "bad_profile.toml" => "proliferation.profile",
        "syntax_error.toml" | "truncated.toml" | "duplicate_key.toml" => "TOML syntax error",
        "too_many_cells.toml" => "GB",
        _ => return None,
    })
}

#[test]
fn the_corpus_base_is_valid() {
    let tmp = tempfile::tempdir().unwrap();
    for f in ["valid.vt3d", "valid.vtu"] {
        let out = tmp.path().join("x.vtu");
        let (code, err) = spheroid(&[os("convert"), corpus().join(f).as_os_str(), out.as_os_str()]);
        assert_eq!(code, Some(0), "{f}: {err}");
    }
}

#[test]
fn malformed_meshes_through_convert_and_forces() {
    let tmp = tempfile::tempdir().unwrap();
    let mut meshes = files("vt3d");
    meshes.extend(files("vtu"));
    for f in &meshes {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let p = problem(&name);
        for out in ["out.vt3d", "out.vtu"] {
            let out = tmp.path().join(out);
            refused(&[os("convert"), f.as_os_str(), out.as_os_str()], &name, p);
        }
        let csv = tmp.path().join("forces.csv");
        refused(
            &[os("forces"), f.as_os_str(), os("--out"), csv.as_os_str()],
            &name,
            p,
        );
        assert!(!csv.exists(), "{name}: forces wrote output");
    }
}

#[test]
fn malformed_meshes_as_the_initial_tissue_of_a_run() {
    let tmp = tempfile::tempdir().unwrap();
    let mut meshes = files("vt3d");
    meshes.extend(files("vtu"));
    for (i, f) in meshes.iter().enumerate() {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let dir = tmp.path().join(format!("run{i}"));
        let set = format!("mesh.initial={}", f.display());
        refused(
            &[
                os("run"),
                os("--quiet"),
                os("--out"),
                dir.as_os_str(),
                os("--set"),
                os(&set),
            ],
            &name,
            problem(&name),
        );
        assert!(
            !dir.exists(),
            "{name}: a run folder was made for a bad input"
        );
    }
}

#[test]
fn malformed_configurations() {
    let tmp = tempfile::tempdir().unwrap();
    let mut configs = files("toml");
    // A folder where the configuration should be.
    configs.push(corpus().join("a_directory.vt3d"));
    for (i, f) in configs.iter().enumerate() {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        // Configurations whose mesh.initial is bad name the mesh file.
        let text = std::fs::read_to_string(f).unwrap_or_default();
        let named = text
            .lines()
            .find_map(|l| l.strip_prefix("initial = \""))
            .filter(|_| name.starts_with("mesh_"))
            .map(|s| s.trim_end_matches('"').to_string())
            .unwrap_or_else(|| name.clone());
        let p = if named == name { problem(&name) } else { None };
        let dir = tmp.path().join(format!("run{i}"));
        let t0 = Instant::now();
        refused(
            &[
                os("run"),
                f.as_os_str(),
                os("--quiet"),
                os("--out"),
                dir.as_os_str(),
            ],
            &named,
            p,
        );
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "{name}: slow refusal"
        );
        let csv = tmp.path().join("forces.csv");
        let mesh = corpus().join("valid.vt3d");
        // `forces` evaluates the mechanics only: a huge `mesh.cells` is no problem there.
        if named == name && name != "too_many_cells.toml" {
            refused(
                &[
                    os("forces"),
                    mesh.as_os_str(),
                    f.as_os_str(),
                    os("--out"),
                    csv.as_os_str(),
                ],
                &name,
                p,
            );
        }
    }
}

#[test]
fn corrupt_checkpoints_through_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let ck = spheroid::run::CHECKPOINT;
    // A real checkpoint to damage.
    let good = tmp.path().join("good");
    let (code, err) = spheroid(&[
        os("run"),
        os("--quiet"),
        os("--out"),
        good.as_os_str(),
        os("--set"),
        os("run.target_cells=52"),
        os("--set"),
        os("proliferation.k0=1"),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let bytes = std::fs::read(good.join(ck)).unwrap();
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x10;
    let mut cases: Vec<(String, Vec<u8>)> = files("ckpt")
        .iter()
        .map(|f| {
            let n = f.file_name().unwrap().to_string_lossy().into_owned();
            (n, std::fs::read(f).unwrap())
        })
        .collect();
    cases.push(("truncated".into(), bytes[..bytes.len() * 2 / 3].to_vec()));
    cases.push(("bit flip".into(), flipped));
    for (i, (what, content)) in cases.iter().enumerate() {
        let dir = tmp.path().join(format!("bad{i}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(good.join("config.toml"), dir.join("config.toml")).unwrap();
        std::fs::write(dir.join(ck), content).unwrap();
        let (code, err) = spheroid(&[os("resume"), dir.as_os_str()]);
        assert_eq!(code, Some(2), "{what}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{what}: {err}");
        assert!(
            err.contains(ck) && err.contains("not a valid checkpoint"),
            "{what}: {err}"
        );
        assert!(!err.contains("panicked"), "{what}: {err}");
    }
    // A folder where the checkpoint should be; no checkpoint; no folder.
    let dir = tmp.path().join("dirck");
    std::fs::create_dir_all(dir.join(ck)).unwrap();
    refused(&[os("resume"), dir.as_os_str()], ck, Some("folder"));
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    refused(
        &[os("resume"), empty.as_os_str()],
        ck,
        Some("no checkpoint"),
    );
    let none = tmp.path().join("nothing");
    refused(
        &[os("resume"), none.as_os_str()],
        "nothing",
        Some("not a run folder"),
    );
    // The undamaged checkpoint still resumes (a finished run: nothing to do).
    let (code, err) = spheroid(&[os("resume"), os("--quiet"), good.as_os_str()]);
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn too_large_a_run_is_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let t0 = Instant::now();
    refused(
        &[
            os("run"),
            os("--out"),
            dir.as_os_str(),
            os("--set"),
            os("mesh.cells=10000000"),
        ],
        "mesh.cells",
        Some("GB"),
    );
    let out = tmp.path().join("big.vt3d");
    refused(
        &[
            os("init"),
            os("--cells"),
            os("10000000"),
            os("--out"),
            out.as_os_str(),
        ],
        "--cells",
        Some("GB"),
    );
    assert!(t0.elapsed() < Duration::from_secs(5));
    assert!(!dir.exists() && !out.exists());
}

#[test]
fn an_output_mesh_of_unknown_format_is_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("big.obj");
    let t0 = Instant::now();
    // Generating 10^5 cells takes about 10 s; the name is refused first.
    refused(
        &[
            os("init"),
            os("--cells"),
            os("100000"),
            os("--no-relax"),
            os("--out"),
            out.as_os_str(),
        ],
        "big.obj",
        Some("unknown mesh format"),
    );
    assert!(t0.elapsed() < Duration::from_secs(5));
    // The output's name is checked before the input is read.
    let input = tmp.path().join("missing.vt3d");
    let relax = [os("relax"), input.as_os_str(), os("--out"), out.as_os_str()];
    refused(&relax, "big.obj", Some("unknown mesh format"));
    let convert = [os("convert"), input.as_os_str(), out.as_os_str()];
    refused(&convert, "big.obj", Some("unknown mesh format"));
    assert!(!out.exists());
}
