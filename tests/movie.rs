//! `spheroid movie` and the run-folder outputs that go with it (`analyze`'s
//! per-snapshot views, `run.movie`, the `S6_mean`/`S6_std` columns), on a tiny
//! run made here.

use spheroid::analysis::movie::{make_movie, MovieError, MovieOptions, MovieView};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn spheroid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spheroid"))
        .args(args)
        .output()
        .expect("spawn spheroid")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spheroid-movie-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

const TINY: [&str; 10] = [
    "--set",
    "mesh.cells=30",
    "--set",
    "run.t_max=1.9",
    "--set",
    "run.output_every=0.5",
    "--set",
    "proliferation.k0=0.5",
    "--set",
    "proliferation.lambda=2",
];

/// A run of 30 cells for 2 τ with a snapshot every 0.5 τ (5 snapshots),
/// made once per test process.
fn run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = tmp("run");
        let mut args = vec!["run", "--out", out.to_str().unwrap(), "--quiet"];
        args.extend(TINY);
        let o = spheroid(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        out
    })
}

/// A copy of the run's folder that a test may damage.
fn copy_run(name: &str) -> PathBuf {
    let to = tmp(name);
    copy_dir(run(), &to);
    to
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

fn snapshot_count(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("snapshots.pvd"))
        .unwrap()
        .matches("<DataSet")
        .count()
}

fn opts(view: MovieView, out: &Path) -> MovieOptions {
    MovieOptions {
        view,
        fps: 8,
        size: 120,
        out: Some(out.to_path_buf()),
        mp4: false,
    }
}

/// The decoded frames: (screen width, height, global palette, [(left, top,
/// width, height, indices)]).
type Frames = (u16, u16, Vec<u8>, Vec<(u16, u16, u16, u16, Vec<u8>)>);

fn decode(path: &Path) -> Frames {
    let mut o = gif::DecodeOptions::new();
    o.set_color_output(gif::ColorOutput::Indexed);
    let mut d = o
        .read_info(std::fs::File::open(path).unwrap())
        .expect("a GIF");
    let (w, h) = (d.width(), d.height());
    let palette = d.global_palette().expect("a global palette").to_vec();
    let mut frames = Vec::new();
    while let Some(f) = d.read_next_frame().expect("a frame decodes") {
        frames.push((f.left, f.top, f.width, f.height, f.buffer.to_vec()));
    }
    (w, h, palette, frames)
}

#[test]
fn one_frame_per_snapshot_all_of_the_same_size() {
    let n = snapshot_count(run());
    assert_eq!(n, 5);
    for view in [MovieView::Outside, MovieView::Section, MovieView::All] {
        let out = tmp(&format!("frames-{}.gif", view.name()));
        let r = make_movie(run(), &opts(view, &out), |_, _, _| {}).unwrap();
        assert_eq!(r.frames, n);
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
        assert_eq!(r.gif, out);
        assert_eq!(r.gif_bytes, std::fs::metadata(&out).unwrap().len());
        assert!(r.mp4.is_none());
        let (w, h, palette, frames) = decode(&out);
        assert_eq!((w as u32, h as u32), (r.width, r.height));
        assert_eq!(palette.len(), 3 * 256);
        assert_eq!(frames.len(), n, "{view:?}");
        let panels = if view == MovieView::All { 3 } else { 1 };
        assert_eq!(w as usize, 120 * panels);
        for (left, top, fw, fh, buf) in &frames {
            assert_eq!((*left, *top, *fw, *fh), (0, 0, w, h));
            assert_eq!(buf.len(), w as usize * h as usize);
        }
        // The spheroid grows in a fixed frame: the first frame has fewer
        // non-white pixels than the last.
        let white = (0..256)
            .position(|i| palette[3 * i..3 * i + 3] == [255, 255, 255])
            .unwrap() as u8;
        let inked = |f: &Vec<u8>| f.iter().filter(|&&i| i != white).count();
        assert!(
            inked(&frames[0].4) < inked(&frames[n - 1].4),
            "{view:?}: {} vs {}",
            inked(&frames[0].4),
            inked(&frames[n - 1].4)
        );
    }
}

#[test]
fn the_same_run_gives_the_same_bytes() {
    let a = tmp("same-a.gif");
    let b = tmp("same-b.gif");
    make_movie(run(), &opts(MovieView::All, &a), |_, _, _| {}).unwrap();
    make_movie(run(), &opts(MovieView::All, &b), |_, _, _| {}).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

#[test]
fn all_frames_hold_the_three_views() {
    let out = tmp("three.gif");
    let o = MovieOptions {
        size: 160,
        ..opts(MovieView::All, &out)
    };
    let r = make_movie(run(), &o, |_, _, _| {}).unwrap();
    let (w, h, pal, frames) = decode(&out);
    let rgb = |i: u8| {
        let k = 3 * i as usize;
        [pal[k], pal[k + 1], pal[k + 2]]
    };
    let (w, h) = (w as usize, h as usize);
    for (.., buf) in &frames {
        // Per third of the frame: the pixels of a red hue (the living layer-1
        // cells, shaded in 3D), and of the exact flat red of a section's cells.
        let mut red = [0usize; 3];
        let mut flat = [0usize; 3];
        for y in 0..h {
            for x in 0..w {
                let c = rgb(buf[y * w + x]);
                let third = 3 * x / w;
                if c[0] > 60 && c[0] as u32 > 3 * c[1] as u32 && c[0] as u32 > 3 * c[2] as u32 {
                    red[third] += 1;
                }
                if c == [0xe8, 0x14, 0x1c] {
                    flat[third] += 1;
                }
            }
        }
        for (k, &n) in red.iter().enumerate() {
            assert!(n > 300, "third {k} holds {n} red pixels: {red:?}");
        }
        // The section (the third panel) is drawn flat, the 3D views shaded.
        assert!(flat[2] > 300 && flat[2] > flat[0].max(flat[1]), "{flat:?}");
    }
    // The side-by-side frame is three single views wide.
    let o = MovieOptions {
        size: 160,
        ..opts(MovieView::Cut, &tmp("three-cut.gif"))
    };
    let single = make_movie(run(), &o, |_, _, _| {}).unwrap();
    assert_eq!(r.width, 3 * single.width);
}

/// The run's `snapshots.pvd` with only the entries `keep` says.
fn keep_entries(dir: &Path, keep: impl Fn(usize) -> bool) {
    let p = dir.join("snapshots.pvd");
    let text = std::fs::read_to_string(&p).unwrap();
    let mut k = 0;
    let mut out = String::new();
    for line in text.lines() {
        if line.contains("<DataSet") {
            k += 1;
            if !keep(k - 1) {
                continue;
            }
        }
        out.push_str(line);
        out.push('\n');
    }
    std::fs::write(&p, out).unwrap();
}

#[test]
fn a_one_snapshot_run_gives_a_one_frame_movie() {
    let dir = copy_run("one");
    keep_entries(&dir, |k| k == 0);
    let r = make_movie(&dir, &MovieOptions::default(), |_, _, _| {}).unwrap();
    assert_eq!(r.gif, dir.join("movie_all.gif"));
    assert_eq!(r.frames, 1);
    assert_eq!(decode(&r.gif).3.len(), 1);
}

#[test]
fn an_empty_or_missing_run_is_a_clear_input_error() {
    let dir = copy_run("empty");
    keep_entries(&dir, |_| false);
    let e = make_movie(&dir, &MovieOptions::default(), |_, _, _| {}).unwrap_err();
    assert!(e.is_input(), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("snapshots.pvd") && msg.contains("no snapshot"),
        "{msg}"
    );
    assert!(!dir.join("movie_all.gif").exists());

    std::fs::remove_file(dir.join("snapshots.pvd")).unwrap();
    let e = make_movie(&dir, &MovieOptions::default(), |_, _, _| {}).unwrap_err();
    assert!(
        e.is_input() && e.to_string().contains("snapshots.pvd"),
        "{e}"
    );

    std::fs::remove_file(dir.join("config.toml")).unwrap();
    let e = make_movie(&dir, &MovieOptions::default(), |_, _, _| {}).unwrap_err();
    assert!(e.is_input() && e.to_string().contains("config.toml"), "{e}");

    let e = make_movie(&tmp("nowhere"), &MovieOptions::default(), |_, _, _| {}).unwrap_err();
    assert!(matches!(e, MovieError::Input { .. }), "{e}");

    // Every snapshot unreadable: an error naming one, not an empty movie.
    let dir = copy_run("all-bad");
    for k in 0..5 {
        std::fs::write(dir.join(format!("snapshots/snap_{k:05}.vtu")), b"<VTKFile").unwrap();
    }
    let e = make_movie(&dir, &MovieOptions::default(), |_, _, _| {}).unwrap_err();
    assert!(
        e.is_input() && e.to_string().contains("snap_00000.vtu"),
        "{e}"
    );
}

#[test]
fn options_out_of_range_are_input_errors() {
    for (fps, size) in [(0, 120), (101, 120), (8, 10), (8, 5000)] {
        let o = MovieOptions {
            fps,
            size,
            ..opts(MovieView::All, &tmp("bad.gif"))
        };
        let e = make_movie(run(), &o, |_, _, _| {}).unwrap_err();
        assert!(matches!(e, MovieError::Option(_)), "{e}");
    }
}

#[test]
fn missing_and_damaged_snapshots_are_skipped_with_a_warning_never_drawn() {
    let dir = copy_run("damaged");
    std::fs::remove_file(dir.join("snapshots/snap_00001.vtu")).unwrap();
    let p = dir.join("snapshots/snap_00003.vtu");
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let out = tmp("damaged.gif");
    let mut calls = Vec::new();
    let r = make_movie(&dir, &opts(MovieView::All, &out), |k, n, _| {
        calls.push((k, n))
    })
    .unwrap();
    assert_eq!(r.frames, 3);
    assert_eq!(r.warnings.len(), 2, "{:?}", r.warnings);
    assert!(r.warnings[0].starts_with("snapshots/snap_00001.vtu: skipped"));
    assert!(r.warnings[1].starts_with("snapshots/snap_00003.vtu: skipped"));
    assert_eq!(decode(&out).3.len(), 3);
    // Progress: every snapshot read, then drawn, up to the total.
    assert_eq!(calls.len(), 5 + 3);
    assert_eq!(calls.last(), Some(&(10, 10)));
    assert!(calls.windows(2).all(|w| w[0].0 < w[1].0));
    // The frames are exactly those of the run without the bad snapshots.
    let clean = copy_run("clean");
    keep_entries(&clean, |k| k != 1 && k != 3);
    let out2 = tmp("clean.gif");
    make_movie(&clean, &opts(MovieView::All, &out2), |_, _, _| {}).unwrap();
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&out2).unwrap());
}

#[test]
fn the_command_line_movie() {
    let dir = copy_run("cli");
    let o = Command::new(env!("CARGO_BIN_EXE_spheroid"))
        .args(["movie", dir.to_str().unwrap(), "--view", "section"])
        .args(["--fps", "4", "--size", "100"])
        .env("PATH", "")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("no ffmpeg on the PATH"), "{err}");
    assert!(err.contains("5 frames"), "{err}");
    let (w, _, _, frames) = decode(&dir.join("movie_section.gif"));
    assert_eq!((w, frames.len()), (100, 5));
    assert!(!dir.join("movie_section.mp4").exists());

    let out = tmp("cli-out.gif");
    let o = spheroid(&[
        "movie",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        o.status.success() && o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(decode(&out).3.len(), 5);

    for bad in [
        vec!["movie", dir.to_str().unwrap(), "--fps", "0"],
        vec!["movie", dir.to_str().unwrap(), "--view", "inside"],
        vec!["movie", "/nonexistent/run"],
    ] {
        let o = spheroid(&bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked"), "{err}");
    }
    // A damaged snapshot: a warning naming it, and the movie of the rest.
    std::fs::write(dir.join("snapshots/snap_00002.vtu"), b"not a vtu").unwrap();
    let o = spheroid(&["movie", dir.to_str().unwrap(), "--quiet"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: snapshots/snap_00002.vtu: skipped"),
        "{err}"
    );
    assert_eq!(decode(&dir.join("movie_all.gif")).3.len(), 4);
}

#[test]
fn analyze_draws_the_3d_views_of_every_snapshot() {
    let dir = copy_run("analyze");
    let o = spheroid(&["analyze", dir.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let size = |f: &str| {
        let png = std::fs::read(dir.join("analysis").join(f)).unwrap();
        spheroid::analysis::raster::png_size(&png).unwrap()
    };
    for k in 0..5 {
        for name in ["view3d", "view3d_cut", "section"] {
            for ext in ["svg", "png"] {
                let f = format!("{name}_{k:05}.{ext}");
                assert!(dir.join("analysis").join(&f).is_file(), "missing {f}");
            }
        }
        assert_eq!(
            size(&format!("view3d_{k:05}.png")),
            size("view3d_00000.png")
        );
    }
    let csv = std::fs::read_to_string(dir.join("analysis.csv")).unwrap();
    assert!(csv.starts_with("t,file,cells,living,necrotic,volume,area,v,S,S6_mean,S6_std\n"));
}

#[test]
fn the_time_series_and_summary_have_s_over_six_sections() {
    use spheroid::analysis::sections::s_over_sections;
    let dir = run();
    let ts = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = ts.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        head,
        "t,cells,living,necrotic,volume,area,v,S,energy,divisions,i_to_h,h_to_i,steps,layers,S6_mean,S6_std"
            .split(',')
            .collect::<Vec<_>>()
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 5);
    for (k, row) in rows.iter().enumerate() {
        let m = spheroid::io::vtu::read(&dir.join(format!("snapshots/snap_{k:05}.vtu"))).unwrap();
        let st = s_over_sections(&m).unwrap().unwrap();
        let (mean, std): (f64, f64) = (row[14].parse().unwrap(), row[15].parse().unwrap());
        assert!(
            (mean - st.mean).abs() < 1e-9 && (std - st.std).abs() < 1e-9,
            "row {k}"
        );
        assert!(mean > 1.0 && std > 0.0 && std < 0.5);
    }
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    // (serde_json's float parsing may be one ulp off.)
    let last = &rows[4];
    for (key, col) in [("S6_mean", 14), ("S6_std", 15), ("S", 7)] {
        let (a, b) = (s[key].as_f64().unwrap(), last[col].parse::<f64>().unwrap());
        assert!((a - b).abs() <= 1e-15 * b.abs(), "{key}: {a} vs {b}");
    }
}

#[test]
fn run_movie_makes_the_movie_at_the_end_of_a_run() {
    let out = tmp("run-movie");
    let mut args = vec!["run", "--out", out.to_str().unwrap(), "--quiet"];
    args.extend(TINY);
    args.extend(["--set", "run.movie=true", "--set", "run.t_max=0.9"]);
    let o = spheroid(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (w, _, _, frames) = decode(&out.join("movie_all.gif"));
    assert_eq!(frames.len(), 3);
    assert_eq!(w, 3 * 360);
    // Off by default.
    assert!(!run().join("movie_all.gif").exists());
    let cfg = std::fs::read_to_string(run().join("config.toml")).unwrap();
    assert!(cfg.contains("movie = false"), "{cfg}");
}

#[test]
fn an_mp4_beside_the_gif_when_ffmpeg_is_on_the_path() {
    let out = tmp("mp4.gif");
    let o = MovieOptions {
        mp4: true,
        ..opts(MovieView::Outside, &out)
    };
    let r = make_movie(run(), &o, |_, _, _| {}).unwrap();
    let Some(ffmpeg) = spheroid::analysis::movie::find_ffmpeg() else {
        assert!(r.mp4.is_none());
        assert!(r.mp4_note.unwrap().contains("no ffmpeg"));
        eprintln!("no ffmpeg on the PATH: the MP4 is not checked");
        return;
    };
    let mp4 = r.mp4.expect("an MP4");
    assert_eq!(mp4, out.with_extension("mp4"));
    // Its frame count and size, from ffprobe beside ffmpeg when there is one.
    let probe = ffmpeg.with_file_name("ffprobe");
    if probe.is_file() {
        let o = Command::new(probe)
            .args(["-v", "error", "-count_frames", "-show_entries"])
            .args(["stream=width,height,nb_read_frames", "-of", "csv=p=0"])
            .arg(&mp4)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert_eq!(
            text.trim(),
            format!("{},{},{}", r.width, r.height, r.frames)
        );
    } else {
        assert!(std::fs::metadata(&mp4).unwrap().len() > 1000);
    }
}
