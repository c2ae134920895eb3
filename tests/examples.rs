//! The user examples of `examples/` run on a small case: `grow` grows a
//! spheroid in its own loop, `measure_run` measures a run folder written by
//! `spheroid run`, and both agree with what the program itself records. The
//! examples' code is compiled into this test, so the examples cannot drift
//! from what is tested.

use std::process::Command;

// The examples' own code, compiled into this test (their `main` unused here).
#[allow(dead_code)]
#[path = "../examples/grow.rs"]
mod grow;
#[allow(dead_code)]
#[path = "../examples/measure_run.rs"]
mod measure_run;

fn text(f: impl FnOnce(&mut Vec<u8>) -> Result<(), Box<dyn std::error::Error>>) -> String {
    let mut buf = Vec::new();
    f(&mut buf).unwrap();
    String::from_utf8(buf).unwrap()
}

#[test]
fn grow_steps_a_spheroid_and_prints_its_measures() {
    let out = text(|b| grow::grow(&["56".into(), "3".into()], b));
    let rows: Vec<Vec<&str>> = out
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('t'))
        .map(|l| l.split('\t').collect())
        .collect();
    assert!(rows.len() >= 2, "{out}");
    let last = rows.last().unwrap();
    let cells: usize = last[1].parse().unwrap();
    let (living, necrotic): (usize, usize) = (last[2].parse().unwrap(), last[3].parse().unwrap());
    let v: f64 = last[4].parse().unwrap();
    assert_eq!(cells, 56, "{out}");
    assert_eq!(living + necrotic, cells, "{out}");
    assert!(v > 0.5 && v <= 1.0, "v = {v}");
    // The layer census counts every cell.
    let census: Vec<usize> = last[6]
        .trim_matches(|c| c == '[' || c == ']')
        .split(", ")
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(census.iter().sum::<usize>(), cells, "{out}");
    // Each division adds one cell to the start's (the first row, t = 0).
    let start: usize = rows[0][1].parse().unwrap();
    assert_eq!(rows[0][0], "0.00", "{out}");
    let last_line = out.lines().last().unwrap();
    assert!(
        last_line.contains(&format!(" {} divisions", cells - start)),
        "{last_line}"
    );
}

#[test]
fn measure_run_reads_a_run_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_spheroid"))
        .args([
            "run",
            "--out",
            dir.to_str().unwrap(),
            "--set",
            "run.target_cells=54",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = text(|b| measure_run::measure_run(&dir, b));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    // The six sections' mean is the run's own S6_mean (printed to 4 digits).
    let s6 = out.lines().find(|l| l.starts_with("S6 = ")).expect(&out);
    let mean: f64 = s6["S6 = ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let recorded = summary["S6_mean"].as_f64().unwrap();
    assert!((mean - recorded).abs() < 6e-5, "{mean} against {recorded}");
    assert_eq!(
        out.lines().filter(|l| l.starts_with("S normal to")).count(),
        6
    );
    // The layer table counts every cell, and λ = 1 leaves only layer 1 living.
    let cells = summary["cells"].as_u64().unwrap() as usize;
    let table: Vec<(usize, usize, usize)> = out
        .lines()
        .skip_while(|l| !l.starts_with("layer"))
        .skip(1)
        .take_while(|l| !l.starts_with("sides"))
        .map(|l| {
            let f: Vec<usize> = l.split('\t').map(|x| x.parse().unwrap()).collect();
            (f[0], f[1], f[2])
        })
        .collect();
    assert_eq!(table.iter().map(|r| r.1).sum::<usize>(), cells, "{out}");
    for &(l, n, living) in &table {
        assert_eq!(living, if l == 1 { n } else { 0 }, "{out}");
    }
    // The side-number fractions sum to 1.
    let f: f64 = out
        .lines()
        .skip_while(|l| !l.starts_with("sides"))
        .skip(1)
        .map(|l| l.split('\t').nth(1).unwrap().parse::<f64>().unwrap())
        .sum();
    assert!((f - 1.0).abs() < 1e-3, "{f}");
}
