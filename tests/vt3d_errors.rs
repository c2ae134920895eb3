//! Malformed `.vt3d` input gives an error with the file and line, never a panic.

use spheroid::io::{vt3d, InputError};
use std::path::Path;

fn good() -> String {
    std::fs::read_to_string(spheroid::testkit::FIXTURE50).unwrap()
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

/// The fixture's element counts and the line numbers of its first edge and
/// first face (blocks: counts, box, vertices, edges, faces, cells, one blank
/// line between blocks), and its first face line's fields.
fn layout(t: &str) -> (usize, usize, usize, Vec<String>) {
    let counts: Vec<usize> = t
        .lines()
        .next()
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    let (nv, ne) = (counts[0], counts[1]);
    let first_edge = 5 + nv + 1;
    let first_face = first_edge + ne + 1;
    let face: Vec<String> = t
        .lines()
        .nth(first_face - 1)
        .unwrap()
        .split_whitespace()
        .map(str::to_string)
        .collect();
    (ne, first_edge, first_face, face)
}

#[test]
fn zero_and_out_of_range_indices() {
    let t = good();
    let (ne, first_edge, first_face, face) = layout(&t);
    let nv: usize = t.split_whitespace().next().unwrap().parse().unwrap();
    let at = format!("line {first_edge}");
    let s = err(&replace_line(&t, first_edge, "0\t34"));
    assert!(s.contains(&at) && s.contains("out of range"), "{s}");
    let s = err(&replace_line(&t, first_edge, &format!("{}\t34", nv + 1)));
    assert!(s.contains(&at), "{s}");
    // An edge index one past the last edge in the first face.
    let mut f = face.clone();
    f[1] = (ne + 1).to_string();
    let s = err(&replace_line(&t, first_face, &f.join("\t")));
    assert!(
        s.contains(&format!("line {first_face}")) && s.contains(&format!("edge index {}", ne + 1)),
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
    let (_, _, first_face, face) = layout(&t);
    let n: usize = face[0].parse().unwrap();
    let mut f = face.clone();
    f[0] = (n + 1).to_string();
    let s = err(&replace_line(&t, first_face, &f.join("\t")));
    assert!(
        s.contains(&format!("line {first_face}")) && s.contains(&format!("lists {n}")),
        "{s}"
    );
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
    let (_, _, first_face, face) = layout(&t);
    // The first edge run backwards: the loop no longer closes head to tail.
    let mut f = face.clone();
    f[1] = match f[1].strip_prefix('-') {
        Some(k) => k.to_string(),
        None => format!("-{}", f[1]),
    };
    let s = err(&replace_line(&t, first_face, &f.join("\t")));
    assert!(s.contains(&format!("line {first_face}")), "{s}");
}

#[test]
fn missing_file_names_it() {
    let e = vt3d::read(Path::new("/nonexistent/x.vt3d")).unwrap_err();
    assert!(matches!(e, InputError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/x.vt3d"));
}
