//! Shape measures and cross-sections against exact values.

use spheroid::analysis::plots::{parse_timeseries, timeseries_svgs};
use spheroid::analysis::svg::{classes_from_layers, cross_section_svg, CellClass};
use spheroid::analysis::{
    central_section, cross_section, reduced_volume, side_histogram, CrossSection,
};
use spheroid::geometry::{cell_volume, tissue_centre};
use spheroid::mesh::{CellId, Mesh, Vec3};
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;

fn aggregate() -> Mesh {
    spheroid::testkit::fixture50_mesh()
}

/// Boxes `[x_k, x_{k+1}] × [0, b] × [0, c]` side by side along x, one cell each.
fn boxes(xs: &[f64], b: f64, c: f64) -> Mesh {
    let n = xs.len() - 1;
    let mut pos = Vec::new();
    for &x in xs {
        for (y, z) in [(0.0, 0.0), (b, 0.0), (b, c), (0.0, c)] {
            pos.push(Vec3::new(x, y, z));
        }
    }
    // Ring k: vertices 4k..4k+3 at x = xs[k], anticlockwise seen from +x.
    let ring = |k: usize| [4 * k, 4 * k + 1, 4 * k + 2, 4 * k + 3];
    let mut faces = Vec::new();
    for k in 0..=n {
        let r = ring(k);
        let wall = vec![r[0], r[1], r[2], r[3]]; // normal +x
        match k {
            0 => faces.push((wall.into_iter().rev().collect(), 0, None)),
            k if k == n => faces.push((wall, n - 1, None)),
            k => faces.push((wall, k - 1, Some(k))),
        }
    }
    for k in 0..n {
        let (a, d) = (ring(k), ring(k + 1));
        for j in 0..4 {
            let j1 = (j + 1) % 4;
            // Side quad between the rings; outward for cell k.
            faces.push((vec![a[j], a[j1], d[j1], d[j]], k, None));
        }
    }
    Mesh::from_polygons(pos, &faces, n).unwrap()
}

fn unit_cube() -> Mesh {
    boxes(&[0.0, 1.0], 1.0, 1.0)
}

/// One cell bounded by a subdivided icosahedron on the unit sphere.
fn icosphere(levels: usize) -> Mesh {
    spheroid::testkit::icosphere(levels, [1.0; 3])
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn cube_reduced_volume_and_sides() {
    let m = unit_cube();
    assert!(close(cell_volume(&m, CellId(0)), 1.0, 1e-14));
    let v = reduced_volume(&m);
    assert!(close(v, (PI / 6.0).sqrt(), 1e-14), "v = {v}");
    assert_eq!(side_histogram(&m), BTreeMap::from([(4, 6)]));
}

#[test]
fn cube_section_through_the_centre() {
    let m = unit_cube();
    // The plane z = 1/2 passes exactly through the centres of the four side faces.
    let s = cross_section(&m, Vec3::new(0.5, 0.5, 0.5), Vec3::z()).unwrap();
    assert_eq!(s.outline.len(), 1);
    assert!(close(s.perimeter(), 4.0, 1e-14), "P = {}", s.perimeter());
    assert!(close(s.area(), 1.0, 1e-14), "A = {}", s.area());
    assert!(close(s.cells_area(), 1.0, 1e-14));
    let sv = s.reduced_perimeter().unwrap();
    assert!(close(sv, 4.0 / (4.0 * PI).sqrt(), 1e-14), "S = {sv}");
    assert!((sv - 1.128).abs() < 1e-3);
    // Tilted: the regular hexagon of side √2/2 through six edge midpoints.
    let s = cross_section(&m, Vec3::new(0.5, 0.5, 0.5), Vec3::new(1.0, 1.0, 1.0)).unwrap();
    assert!(
        close(s.area(), 3.0 * 3f64.sqrt() / 4.0, 1e-14),
        "A = {}",
        s.area()
    );
    assert!(
        close(s.perimeter(), 3.0 * 2f64.sqrt(), 1e-14),
        "P = {}",
        s.perimeter()
    );
}

#[test]
fn planes_through_vertices_and_faces_follow_the_limit_from_below() {
    let m = unit_cube();
    // Through two opposite vertical edges: a √2 × 1 rectangle.
    let s = cross_section(&m, Vec3::new(1.0, 0.0, 0.3), Vec3::new(1.0, 1.0, 0.0)).unwrap();
    assert!(close(s.area(), 2f64.sqrt(), 1e-14), "A = {}", s.area());
    assert!(close(s.perimeter(), 2.0 + 2.0 * 2f64.sqrt(), 1e-14));
    // Through one corner only, tilted: the cut is empty or a point.
    let s = cross_section(&m, Vec3::new(1.0, 1.0, 1.0), Vec3::new(1.0, 1.0, 1.0)).unwrap();
    assert!(s.area().abs() < 1e-14 && s.reduced_perimeter().is_none());
    // The top face lies in the plane z = 1: the cut is the limit from below (the square).
    let s = cross_section(&m, Vec3::new(0.0, 0.0, 1.0), Vec3::z()).unwrap();
    assert!(close(s.area(), 1.0, 1e-14) && close(s.perimeter(), 4.0, 1e-14));
    // The bottom face lies in z = 0: the limit from below is empty.
    let s = cross_section(&m, Vec3::zeros(), Vec3::z()).unwrap();
    assert!(s.cells.is_empty() && s.outline.is_empty());
    assert!(cross_section(&m, Vec3::zeros(), Vec3::zeros()).is_err());
}

#[test]
fn elongated_box_measures_are_exact() {
    let (a, b, c) = (3.0, 1.0, 0.5);
    let m = boxes(&[0.0, a], b, c);
    let v_exact = 6.0 * PI.sqrt() * a * b * c / (2.0 * (a * b + b * c + c * a)).powf(1.5);
    assert!(
        close(reduced_volume(&m), v_exact, 1e-14),
        "{} vs {v_exact}",
        reduced_volume(&m)
    );
    let mid = Vec3::new(a / 2.0, b / 2.0, c / 2.0);
    let s = cross_section(&m, mid, Vec3::z()).unwrap();
    let s_exact = 2.0 * (a + b) / (4.0 * PI * a * b).sqrt();
    assert!(close(s.reduced_perimeter().unwrap(), s_exact, 1e-14));
    let s = cross_section(&m, mid, Vec3::x()).unwrap();
    let s_exact = 2.0 * (b + c) / (4.0 * PI * b * c).sqrt();
    assert!(close(s.reduced_perimeter().unwrap(), s_exact, 1e-14));
}

#[test]
fn sphere_approximations_converge_to_one() {
    // Inscribed polyhedra: the errors in v and S fall like h², by about 4 per level.
    let mut prev: Option<(f64, f64)> = None;
    for level in 2..=5 {
        let m = icosphere(level);
        assert!(cell_volume(&m, CellId(0)) > 0.0);
        let v = reduced_volume(&m);
        let s = central_section(&m, Vec3::new(0.3, 0.2, 1.0)).unwrap();
        let sv = s.reduced_perimeter().unwrap();
        let (ev, es) = (1.0 - v, sv - 1.0);
        eprintln!("icosphere level {level}: 1 - v = {ev:.3e}, S - 1 = {es:.3e}");
        assert!(ev > 0.0 && es > 0.0, "level {level}: v = {v}, S = {sv}");
        if let Some((pv, ps)) = prev {
            assert!(
                ev < pv / 3.0 && es < ps / 3.0,
                "level {level}: {ev} {es} after {pv} {ps}"
            );
        }
        prev = Some((ev, es));
        if level == 5 {
            // 20480 faces.
            assert!(ev < 2e-4, "v = {v}");
            assert!(es < 2e-4, "S = {sv}");
            assert!(close(s.area(), PI, 5e-3), "A = {}", s.area());
        }
    }
}

/// `∫ A(z) dz` by Simpson's rule between consecutive heights of the points that
/// bound the fan triangles: exact, since the section area of a triangulated
/// surface is quadratic in `z` between them. Equals the volume (Cavalieri).
fn integrate_sections(
    m: &Mesh,
    n: Vec3,
    heights: &[f64],
    area: impl Fn(&CrossSection) -> f64,
) -> f64 {
    let n = n.normalize();
    let mut hs = heights.to_vec();
    hs.sort_by(f64::total_cmp);
    hs.dedup();
    let a_at = |h: f64| area(&cross_section(m, n * h, n).unwrap());
    let mut total = 0.0;
    for w in hs.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        if hi - lo < 1e-12 {
            continue;
        }
        total += (hi - lo) / 6.0 * (a_at(lo) + 4.0 * a_at(0.5 * (lo + hi)) + a_at(hi));
    }
    total
}

fn fan_heights(m: &Mesh, n: Vec3, faces: impl Iterator<Item = spheroid::mesh::FaceId>) -> Vec<f64> {
    let n = n.normalize();
    let mut hs = Vec::new();
    for f in faces {
        hs.push(spheroid::geometry::face_centre(m, f).dot(&n));
        hs.extend(m.face_vertices(f).iter().map(|&v| m.pos(v).dot(&n)));
    }
    hs
}

#[test]
fn sections_integrate_to_the_cell_volumes() {
    let m = aggregate();
    let n = Vec3::new(0.2, -0.4, 1.0);
    for c in [CellId(0), CellId(17), CellId(42)] {
        let hs = fan_heights(&m, n, m.cell_faces(c).iter().map(|(f, _)| *f));
        let vol = integrate_sections(&m, n, &hs, |s| s.cell(c).map_or(0.0, |x| x.area));
        let exact = cell_volume(&m, c);
        eprintln!("{c}: ∫A dz - V = {:.2e}", vol - exact);
        assert!(close(vol, exact, 1e-12), "{c}: ∫A = {vol}, V = {exact}");
    }
    // The whole tissue through its outline.
    let hs = fan_heights(&m, n, m.faces());
    let vol = integrate_sections(&m, n, &hs, |s| s.area());
    let exact: f64 = m.cells().map(|c| cell_volume(&m, c)).sum();
    eprintln!("tissue: ∫A dz - V = {:.2e}", vol - exact);
    assert!(close(vol, exact, 1e-11), "∫A = {vol}, V = {exact}");
}

#[test]
fn aggregate_measures_are_sane() {
    let m = aggregate();
    let v = reduced_volume(&m);
    assert!(v > 0.5 && v < 1.0, "v = {v}");
    let h = side_histogram(&m);
    // One exterior face per surface cell: the fixture's 45.
    assert_eq!(h.values().sum::<usize>(), 45);
    for normal in [Vec3::z(), Vec3::x(), Vec3::y(), Vec3::new(1.0, 2.0, 3.0)] {
        let s = central_section(&m, normal).unwrap();
        let sv = s.reduced_perimeter().unwrap();
        assert!((1.0..2.0).contains(&sv), "S = {sv} for normal {normal:?}");
        assert!(close(s.area(), s.cells_area(), 1e-10 * s.area()));
        for c in &s.cells {
            assert!(c.area > 0.0, "{} has section area {}", c.cell, c.area);
        }
        // Every cut cell touching the outline is a surface cell.
        assert!(s.cells.len() >= 5);
    }
}

#[test]
fn living_necrotic_interface_of_two_boxes() {
    let m = boxes(&[0.0, 1.0, 2.0], 1.0, 1.0);
    let s = cross_section(&m, Vec3::new(1.0, 0.5, 0.5), Vec3::new(0.0, 0.3, 1.0)).unwrap();
    // The plane goes through the shared wall x = 1; tilted, the wall's cut has
    // length √(1 + 0.3²)... of the unit square's chord: from y = 0 to y = 1 at slope 0.3.
    let necrotic = |c: CellId| c == CellId(0);
    let len = s.interface_length(necrotic);
    assert!(
        close(len, (1.0f64 + 0.09).sqrt(), 1e-14),
        "LNI length {len}"
    );
    assert!(close(s.interface_length(|_| true), 0.0, 0.0));
    assert_eq!(s.cells.len(), 2);
    assert!(close(s.cells[0].area, s.cells[1].area, 1e-14));
}

#[test]
fn svg_picture_has_cells_outline_lni_and_legend() {
    let m = aggregate();
    let layers = spheroid::biology::layers(&m);
    let classes = classes_from_layers(&layers, 1);
    assert!(classes.contains(&Some(CellClass::Necrotic)));
    let s = central_section(&m, Vec3::z()).unwrap();
    let legend = vec![
        ("Γ_LNI".to_string(), "9".to_string()),
        ("λ".to_string(), "1 <&>".to_string()),
    ];
    let svg = cross_section_svg(&s, &classes, &legend);
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches("<title>cell ").count(), s.cells.len());
    assert!(svg.contains("id=\"outline\""));
    let has_lni = !s
        .interface_segments(|c| matches!(classes[c.idx()], Some(CellClass::Necrotic)))
        .is_empty();
    assert_eq!(svg.contains("id=\"lni\""), has_lni);
    assert!(svg.contains("Γ_LNI = 9") && svg.contains("λ = 1 &lt;&amp;&gt;"));
    assert!(svg.contains("#9a9a9a") && svg.contains("#e8141c"));
    // Deterministic.
    assert_eq!(svg, cross_section_svg(&s, &classes, &legend));
    if let Ok(dir) = std::env::var("SPHEROID_TEST_OUT") {
        std::fs::write(Path::new(&dir).join("cross_section.svg"), &svg).unwrap();
    }
}

#[test]
fn timeseries_plots() {
    let csv = "t,cells,living,necrotic,volume,area,v,S,energy,divisions,i_to_h,h_to_i\n\
               0,50,43,7,49,70,0.9,1.05,80,0,0,0\n\
               10,60,50,10,59,80,0.91,1.04,90,10,2,1\n\
               20,72,55,17,nan,,0.92,1.06,95,22,5,3\n";
    let ts = parse_timeseries(csv, Path::new("ts.csv")).unwrap();
    assert_eq!(ts.rows.len(), 3);
    assert!(ts.column("volume").unwrap()[2].is_nan());
    let plots = timeseries_svgs(&ts).unwrap();
    let names: Vec<&str> = plots.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "cells.svg",
            "shape.svg",
            "living_necrotic.svg",
            "events.svg",
            "energy.svg"
        ]
    );
    for (n, svg) in &plots {
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{n}"
        );
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "{n}");
    }
    assert!(plots[1].1.contains("S (reduced perimeter)"));
    // events.svg: per series one polyline for the curve and one in the legend.
    let events = &plots[3].1;
    for (label, colour) in [
        ("divisions", "#1F4FB4"),
        ("I→H", "#2CA02C"),
        ("H→I", "#D0402A"),
    ] {
        assert!(events.contains(&format!("\n{label}\n</text>")), "{label}");
        let polylines = format!("<polyline fill=\"none\" opacity=\"1\" stroke=\"{colour}\"");
        assert_eq!(events.matches(&polylines).count(), 2, "{label}");
    }
    // The same series give the same SVG; each parses and rasterizes.
    assert_eq!(plots, timeseries_svgs(&ts).unwrap());
    for (n, svg) in &plots {
        assert!(
            spheroid::analysis::raster::svg_to_png(svg, 1.0).is_ok(),
            "{n}"
        );
    }
    let e = parse_timeseries("t,cells\n1,2\n3\n", Path::new("ts.csv")).unwrap_err();
    assert!(e.to_string().contains("ts.csv: line 3"), "{e}");
    let ts = parse_timeseries("cells\n1\n", Path::new("x.csv")).unwrap();
    assert!(timeseries_svgs(&ts).is_err());
    if let Ok(dir) = std::env::var("SPHEROID_TEST_OUT") {
        for (n, svg) in &plots {
            std::fs::write(Path::new(&dir).join(n), svg).unwrap();
        }
    }
}

#[test]
fn the_tissue_centre_section_is_the_central_section() {
    let m = aggregate();
    let a = central_section(&m, Vec3::z()).unwrap();
    let b = cross_section(&m, tissue_centre(&m), Vec3::z()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn shape_measures_agree_with_the_parts() {
    let m = aggregate();
    let sm = spheroid::analysis::shape_measures(&m).unwrap();
    assert_eq!(sm.v, reduced_volume(&m));
    assert_eq!(
        sm.s,
        central_section(&m, Vec3::z()).unwrap().reduced_perimeter()
    );
    let mean: f64 = [Vec3::x(), Vec3::y(), Vec3::z()]
        .iter()
        .map(|&n| central_section(&m, n).unwrap().reduced_perimeter().unwrap())
        .sum::<f64>()
        / 3.0;
    assert!(close(sm.s_mean_xyz.unwrap(), mean, 1e-15));
    let vol: f64 = m.cells().map(|c| cell_volume(&m, c)).sum();
    assert!(close(sm.volume, vol, 1e-12));
    eprintln!(
        "aggregate50: V = {}, A = {}, v = {}, S = {:?}, S_xyz = {:?}",
        sm.volume, sm.area, sm.v, sm.s, sm.s_mean_xyz
    );
}

#[test]
fn plots_and_pictures_are_written_to_files() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("timeseries.csv");
    std::fs::write(&csv, "t,cells,v,S\n0,50,0.9,1.1\n1,55,0.91,1.08\n").unwrap();
    let files = spheroid::analysis::plots::write_timeseries_plots(&csv, dir.path()).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["cells.svg", "shape.svg"]);
    for f in &files {
        assert!(std::fs::read_to_string(f).unwrap().starts_with("<svg"));
    }
    let missing = dir.path().join("nope.csv");
    let e = spheroid::analysis::plots::write_timeseries_plots(&missing, dir.path()).unwrap_err();
    assert!(e.to_string().contains("nope.csv"));

    let m = aggregate();
    let layers = spheroid::biology::layers(&m);
    let svg = spheroid::analysis::svg::central_section_svg(&m, &layers, 2, &[]).unwrap();
    let s = central_section(&m, Vec3::z()).unwrap();
    assert_eq!(
        svg,
        cross_section_svg(&s, &classes_from_layers(&layers, 2), &[])
    );
}

// ----- 3D views and PNG output ---------------------------------------------------------

use spheroid::analysis::raster::{png_size, svg_to_png, write_svg_and_png};
use spheroid::analysis::view3d::{render, standard_views, Part, View};

fn ortho(eye: Vec3) -> View {
    View {
        eye,
        up: Vec3::z(),
        perspective: None,
        light: Vec3::new(0.2, 0.3, 1.0),
        size: 400.0,
    }
}

fn layer1(m: &Mesh) -> Vec<Option<CellClass>> {
    vec![Some(CellClass::Living { layer: 1 }); m.cell_capacity()]
}

/// The `width`/`height` attribute of an SVG's root element.
fn svg_dim(svg: &str, key: &str) -> f64 {
    let at = svg.find(&format!(" {key}=\"")).unwrap() + key.len() + 3;
    let end = svg[at..].find('"').unwrap() + at;
    svg[at..end].parse().unwrap()
}

#[test]
fn a_cube_seen_along_an_axis_shows_one_face() {
    let m = unit_cube();
    let classes = layer1(&m);
    for perspective in [None, Some(3.0)] {
        for (eye, z) in [(Vec3::z(), 1.0), (-Vec3::z(), 0.0)] {
            let view = View {
                perspective,
                ..ortho(eye)
            };
            let r = render(&m, &classes, Part::Whole, &view).unwrap();
            assert_eq!(r.polygons.len(), 1, "{eye:?} {perspective:?}");
            let p = &r.polygons[0];
            // The face toward the viewer, with its outward normal.
            for &v in m.face_vertices(p.face) {
                assert_eq!(m.pos(v).z, z);
            }
            assert!((p.normal - eye).norm() < 1e-12);
            assert_eq!(p.points.len(), 4);
        }
    }
}

#[test]
fn a_cube_seen_obliquely_shows_the_three_faces_at_its_nearest_corner() {
    let m = unit_cube();
    let classes = layer1(&m);
    for eye in [
        Vec3::new(1.0, 0.7, 0.4),
        Vec3::new(-0.3, 0.8, -1.0),
        Vec3::new(0.5, -1.0, 0.2),
    ] {
        let r = render(&m, &classes, Part::Whole, &ortho(eye)).unwrap();
        let nearest = m
            .vertices()
            .max_by(|&a, &b| m.pos(a).dot(&eye).total_cmp(&m.pos(b).dot(&eye)))
            .unwrap();
        assert_eq!(r.polygons.len(), 3, "{eye:?}");
        for p in &r.polygons {
            assert!(m.face_vertices(p.face).contains(&nearest));
            assert!(p.normal.dot(&eye) > 0.0);
        }
        // Farthest first.
        assert!(r.polygons.windows(2).all(|w| w[0].depth >= w[1].depth));
        // Two faces seen edge-on are culled too.
        let edge_on = Vec3::new(eye.x, eye.y, 0.0);
        let r = render(&m, &classes, Part::Whole, &ortho(edge_on)).unwrap();
        assert_eq!(r.polygons.len(), 2);
    }
}

#[test]
fn cut_away_exposes_the_faces_between_shown_and_hidden_cells() {
    // Two boxes along x; keep the one with centre x < 1 and look from +x.
    let m = boxes(&[0.0, 1.0, 2.0], 1.0, 1.0);
    let classes = vec![
        Some(CellClass::Necrotic),
        Some(CellClass::Living { layer: 1 }),
    ];
    let view = ortho(Vec3::x());
    let whole = render(&m, &classes, Part::Whole, &view).unwrap();
    assert_eq!(whole.polygons.len(), 1);
    assert_eq!(whole.polygons[0].cell, CellId(1));
    let cut = Part::CutAway {
        point: Vec3::new(1.0, 0.5, 0.5),
        normal: Vec3::x(),
    };
    let r = render(&m, &classes, cut, &view).unwrap();
    assert_eq!(r.polygons.len(), 1);
    let p = &r.polygons[0];
    assert_eq!((p.cell, p.class), (CellId(0), Some(CellClass::Necrotic)));
    assert_eq!(Some(p.face), m.shared_face(m_cell(0), m_cell(1)));
    // The necrotic grey, Lambert-shaded: a grey below the base colour.
    assert!(p.fill[0] == p.fill[1] && p.fill[1] == p.fill[2] && p.fill[0] <= 0x9a);
    // Seen from −x, the cut hides box 1 and shows box 0's far end.
    let r = render(&m, &classes, cut, &ortho(-Vec3::x())).unwrap();
    assert_eq!(r.polygons.len(), 1);
    assert_eq!(r.polygons[0].cell, CellId(0));
}

fn m_cell(k: usize) -> spheroid::mesh::Region {
    spheroid::mesh::Region::Cell(CellId(k as u32))
}

#[test]
fn front_and_back_views_partition_the_exterior_faces() {
    let m = aggregate();
    let classes = layer1(&m);
    let e = Vec3::new(0.31, -0.52, 0.79);
    let front = render(&m, &classes, Part::Whole, &ortho(e)).unwrap();
    let back = render(&m, &classes, Part::Whole, &ortho(-e)).unwrap();
    let a: std::collections::BTreeSet<_> = front.polygons.iter().map(|p| p.face).collect();
    let b: std::collections::BTreeSet<_> = back.polygons.iter().map(|p| p.face).collect();
    assert_eq!(a.len(), front.polygons.len());
    assert!(a.is_disjoint(&b), "a face drawn from both sides");
    let exterior: std::collections::BTreeSet<_> =
        m.faces().filter(|&f| m.is_exterior_face(f)).collect();
    let union: std::collections::BTreeSet<_> = a.union(&b).copied().collect();
    assert_eq!(union, exterior);
    // Roughly half each way.
    let n = exterior.len() as f64;
    assert!(a.len() as f64 > 0.3 * n && (a.len() as f64) < 0.7 * n);
    for p in &front.polygons {
        assert!(p.normal.dot(&e) > 0.0);
    }
}

#[test]
fn cut_away_of_a_generated_aggregate_shows_the_layers() {
    let m = spheroid::init::generate(300, 7).unwrap();
    let layers = spheroid::biology::layers(&m);
    let classes = classes_from_layers(&layers, 1);
    let view = View::default();
    let whole = render(&m, &classes, Part::Whole, &view).unwrap();
    // The outside is all layer 1.
    assert!(!whole.polygons.is_empty());
    assert!(whole
        .polygons
        .iter()
        .all(|p| p.class == Some(CellClass::Living { layer: 1 }) && m.is_exterior_face(p.face)));
    let part = Part::lower_half(&m);
    let cut = render(&m, &classes, part, &view).unwrap();
    let has = |c: CellClass| cut.polygons.iter().any(|p| p.class == Some(c));
    assert!(has(CellClass::Necrotic) && has(CellClass::Living { layer: 1 }));
    let zc = tissue_centre(&m).z;
    for p in &cut.polygons {
        assert!(spheroid::geometry::cell_centre(&m, p.cell).z < zc);
    }
    // Some of the drawn faces are interior faces opened by the cut.
    assert!(cut.polygons.iter().any(|p| !m.is_exterior_face(p.face)));
    assert!(cut.polygons.windows(2).all(|w| w[0].depth >= w[1].depth));
    // Everything lies in the picture.
    for p in whole.polygons.iter().chain(&cut.polygons) {
        for q in &p.points {
            assert!(q.iter().all(|&x| (0.0..=view.size).contains(&x)), "{q:?}");
        }
    }
    let svg = cut.to_svg("cut", &[("λ".into(), "1".into())]);
    assert_eq!(svg.matches("<path ").count(), cut.polygons.len());
    assert!(svg.contains("necrotic") && svg.contains("living, layer 1"));
    assert!(!svg.contains("living, layer 2"));
    let [(n1, s1), (n2, s2)] = standard_views(&m, &layers, 1, &[]).unwrap();
    assert_eq!((n1, n2), ("view3d", "view3d_cut"));
    assert_eq!(s2.matches("<path ").count(), cut.polygons.len());
    assert_eq!(s1.matches("<path ").count(), whole.polygons.len());
    // Deterministic.
    assert_eq!(standard_views(&m, &layers, 1, &[]).unwrap()[1].1, s2);
}

#[test]
fn bad_views_are_errors() {
    let m = unit_cube();
    let c = layer1(&m);
    let bad = [
        View {
            eye: Vec3::zeros(),
            ..View::default()
        },
        View {
            perspective: Some(0.5),
            ..View::default()
        },
        View {
            size: f64::NAN,
            ..View::default()
        },
    ];
    for v in bad {
        assert!(render(&m, &c, Part::Whole, &v).is_err());
    }
    let plane = Part::CutAway {
        point: Vec3::zeros(),
        normal: Vec3::zeros(),
    };
    assert!(render(&m, &c, plane, &View::default()).is_err());
}

#[test]
fn pictures_rasterize_to_pngs_of_their_size() {
    let m = aggregate();
    let layers = spheroid::biology::layers(&m);
    let dir = tempfile::tempdir().unwrap();
    let section = spheroid::analysis::svg::central_section_svg(&m, &layers, 1, &[]).unwrap();
    let [(_, whole), (_, cut)] = standard_views(&m, &layers, 1, &[]).unwrap();
    for (name, svg) in [("cs.svg", section), ("v.svg", whole), ("c.svg", cut)] {
        let png = svg_to_png(&svg, 1.5).unwrap();
        let (w, h) = png_size(&png).unwrap();
        assert_eq!(w, (svg_dim(&svg, "width") * 1.5).ceil() as u32, "{name}");
        assert_eq!(h, (svg_dim(&svg, "height") * 1.5).ceil() as u32, "{name}");
        let path = dir.path().join(name);
        write_svg_and_png(&path, &svg, 1.5).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), svg);
        assert_eq!(std::fs::read(path.with_extension("png")).unwrap(), png);
    }
    // A broken SVG still gets written; its PNG is an error naming the file.
    let e = write_svg_and_png(&dir.path().join("bad.svg"), "<svg", 1.0).unwrap_err();
    assert!(e.to_string().contains("bad.png"), "{e}");
}
