//! Malformed `.vt3d` input gives an error with the file and line, never a panic.

use spheroid::io::{vt3d, InputError};
use std::path::Path;

fn good() -> String {
    std::fs::read_to_string(spheroid::testkit::AGGREGATE50).unwrap()
}

fn err(text: &str) -> String {
    match vt3d::parse(text, Path::new("bad.vt3d")) {
        Ok(_) => panic!("accepted a malformed file"),
        Err(e) => {
            let s = e.to_string();
            assert!(s.starts_with("bad.vt3d"), "{s}");
            s
        }
    }
}

fn replace_line(text: &str, no: usize, with: &str) -> String {
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            if i + 1 == no {
                with.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn truncated_file() {
    let t = good();
    let cut: String = t.lines().take(400).collect::<Vec<_>>().join("\n");
    let s = err(&cut);
    assert!(s.contains("line"), "{s}");
}

#[test]
fn empty_file() {
    assert!(err("").contains("empty"));
}

#[test]
fn wrong_counts() {
    let t = good();
    let s = err(&replace_line(&t, 1, "226\t450\t276\t50"));
    assert!(s.contains("line 5") && s.contains("vertex block"), "{s}");
}

#[test]
fn huge_counts_do_not_allocate() {
    let s = err("999999999999 1 1 1\n\n1 1 1\n");
    assert!(s.contains("line 1"), "{s}");
}

#[test]
fn zero_and_out_of_range_indices() {
    let t = good();
    // Line 231 is the first edge line.
    let s = err(&replace_line(&t, 231, "0\t34"));
    assert!(s.contains("line 231") && s.contains("out of range"), "{s}");
    let s = err(&replace_line(&t, 231, "226\t34"));
    assert!(s.contains("line 231"), "{s}");
    // Line 682 is the first face line.
    let s = err(&replace_line(&t, 682, "6\t451\t-377\t356\t60\t274\t8"));
    assert!(
        s.contains("line 682") && s.contains("edge index 451"),
        "{s}"
    );
}

#[test]
fn non_numeric_and_non_finite_fields() {
    let t = good();
    let s = err(&replace_line(&t, 5, "9.5\tabc\t8.1"));
    assert!(s.contains("line 5") && s.contains("abc"), "{s}");
    let s = err(&replace_line(&t, 5, "9.5\tNaN\t8.1"));
    assert!(s.contains("line 5") && s.contains("finite"), "{s}");
    let s = err(&replace_line(&t, 5, "9.5\tinf\t8.1"));
    assert!(s.contains("line 5"), "{s}");
}

#[test]
fn count_mismatch_within_a_line() {
    let t = good();
    let s = err(&replace_line(&t, 682, "7\t450\t-377\t356\t60\t274\t8"));
    assert!(s.contains("line 682") && s.contains("lists 6"), "{s}");
}

#[test]
fn open_cell() {
    let t = good();
    // The first cell line: drop its last face.
    let lines: Vec<&str> = t.lines().collect();
    let first_cell = lines.iter().rposition(|l| l.trim().is_empty()).unwrap() + 2;
    let fields: Vec<&str> = lines[first_cell - 1].split_whitespace().collect();
    let n: usize = fields[0].parse().unwrap();
    let shorter = format!("{}\t{}", n - 1, fields[1..n].join("\t"));
    let s = err(&replace_line(&t, first_cell, &shorter));
    assert!(s.contains("line"), "{s}");
}

#[test]
fn broken_face_loop() {
    let t = good();
    let s = err(&replace_line(&t, 682, "6\t-450\t-377\t356\t60\t274\t8"));
    assert!(s.contains("line 682"), "{s}");
}

#[test]
fn missing_file_names_it() {
    let e = vt3d::read(Path::new("/nonexistent/x.vt3d")).unwrap_err();
    assert!(matches!(e, InputError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/x.vt3d"));
}
