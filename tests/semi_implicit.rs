//! The semi-implicit step (`integrator.kind = "implicit"`): its Gauss–Newton
//! pieces, its matrix and Woodbury solve (with `S` by CG and by the Cholesky
//! on its kept analysis, also after a rearrangement), events after a large
//! step, first-order convergence and the controller's state on resume.
use nalgebra::{DMatrix, DVector};
use spheroid::energy::hessian::Hessian;
use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::integrate::semi_implicit::{
    self, ControllerState, Layout, Pieces, SSolver, StepMatrix, Stepper,
};
use spheroid::integrate::{Explicit, Scheme};
use spheroid::io::config::{Config, IntegratorKind};
use spheroid::mesh::Vec3;
use spheroid::sim::{SimParams, Simulation};
use spheroid::tissue::Tissue;

fn small() -> Tissue {
    let mut t = spheroid::testkit::fixture50();
    spheroid::testkit::perturb(&mut t, 0.02, 7);
    t
}

fn assemble(t: &Tissue, p: &EnergyParams, pieces: Pieces) -> (Layout, StepMatrix) {
    let mut lay = Layout::default();
    lay.update(t);
    let mut mat = StepMatrix::default();
    mat.fill(&lay, t, p, pieces);
    (lay, mat)
}

fn min_eig(a: &DMatrix<f64>) -> (f64, f64) {
    let e = a.clone().symmetric_eigen().eigenvalues;
    (e.min(), e.max())
}

/// (With the Gauss–Newton face pieces, and with every face's majorant.)
#[test]
fn the_gauss_newton_pieces_are_psd_and_the_step_matrix_spd_at_every_dt() {
    let t = small();
    let p = EnergyParams::default();
    for thin_below in [0.0, 1e3] {
        let (lay, mat) = assemble(
            &t,
            &p,
            Pieces {
                cone_below: 0.01,
                thin_below,
                ..Pieces::default()
            },
        );
        let b = mat.dense_b(&lay);
        let g = mat.dense_g(&lay);
        let (lo, hi) = min_eig(&b);
        assert!(hi > 0.0);
        assert!(
            lo >= -1e-10 * hi,
            "B has eigenvalue {lo} (largest {hi}), thin below {thin_below}"
        );
        let h = &b + &g * g.transpose() * (2.0 * p.kappa_v);
        for dt in [1e-4, 1e-2, 1.0, 1e2] {
            let a = &h + DMatrix::identity(h.nrows(), h.nrows()) / dt;
            assert!(a.clone().cholesky().is_some(), "not SPD at dt = {dt}");
            let (lo, _) = min_eig(&a);
            assert!(lo >= 0.99 / dt, "smallest eigenvalue {lo} at dt = {dt}");
        }
    }
}

/// Where the dropped parts vanish — no face tension (no area curvature) and
/// every cell at its preferred volume (no pressure curvature) — `B + 2κGGᵀ`
/// is the exact Hessian (edges and the volume's Gauss–Newton part are exact).
#[test]
fn the_step_matrix_is_the_exact_hessian_where_the_dropped_parts_vanish() {
    let mut t = small();
    for c in t.mesh.cells().collect::<Vec<_>>() {
        t.target_volume[c.idx()] = spheroid::geometry::cell_volume(&t.mesh, c);
    }
    let p = EnergyParams {
        gamma_surface: 0.0,
        gamma_bulk: 0.0,
        gamma_lni: 0.0,
        ..EnergyParams::default()
    };
    let (lay, mat) = assemble(&t, &p, Pieces::default());
    let g = mat.dense_g(&lay);
    let h = mat.dense_b(&lay) + &g * g.transpose() * (2.0 * p.kappa_v);
    let mut exact = Hessian::new();
    let mut mech = Mechanics::new();
    let mut forces = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    exact.assemble(&t, &mut mech, &p, &mut forces);
    let scale = h.amax();
    let mut worst: f64 = 0.0;
    for (i, &vi) in lay.vertices().iter().enumerate() {
        let di = exact.dof(vi).unwrap();
        for (j, &vj) in lay.vertices().iter().enumerate() {
            let dj = exact.dof(vj).unwrap();
            for r in 0..3 {
                for c in 0..3 {
                    let x = exact.entry(3 * di + r, 3 * dj + c);
                    worst = worst.max((h[(3 * i + r, 3 * j + c)] - x).abs());
                }
            }
        }
    }
    assert!(
        worst <= 1e-9 * scale,
        "largest difference {worst} (scale {scale})"
    );
    // And the area part alone is what the exact Hessian loses when the
    // pressures vanish and the faces have tension: their difference is the
    // indefinite remainder n̂·∇²t, of zero trace on every diagonal block.
    let q = EnergyParams::default();
    let (lay, mat) = assemble(
        &t,
        &q,
        Pieces {
            edges: false,
            ..Pieces::default()
        },
    );
    let (lay0, mat0) = assemble(
        &t,
        &q,
        Pieces {
            area: false,
            edges: false,
            ..Pieces::default()
        },
    );
    assert_eq!(lay.n_unknowns(), lay0.n_unknowns());
    let area = mat.dense_b(&lay) - mat0.dense_b(&lay0);
    let (lo, hi) = min_eig(&area);
    assert!(hi > 0.0 && lo >= -1e-10 * hi);
}

fn semi_implicit_params(dt: f64) -> (Config, SimParams) {
    let mut c = Config::default();
    c.integrator.kind = IntegratorKind::Implicit;
    c.integrator.dt = dt;
    let mut p = SimParams::from_config(&c);
    p.proliferation.k0 = 0.0;
    (c, p)
}

/// Put edge `e` at length `l` (its ends moved symmetrically along it) and
/// give it tension `gamma`.
fn set_edge(t: &mut Tissue, e: spheroid::mesh::EdgeId, l: f64, gamma: f64) {
    let ed = t.mesh.edge(e);
    let (a, b) = (t.mesh.pos(ed.tail), t.mesh.pos(ed.head));
    let mid = 0.5 * (a + b);
    let dir = (b - a).normalize();
    t.mesh.set_pos(ed.tail, mid - 0.5 * l * dir);
    t.mesh.set_pos(ed.head, mid + 0.5 * l * dir);
    t.edge_tension[e.idx()] = gamma;
}

/// One fixed step (`dt_min = dt_max = dt`, no error control) on a tissue
/// whose edge `e` starts `3 ℓ_th` long — outside the start-of-step
/// candidates — under tension `gamma`. Returns (reversed, rearranged, end
/// length), or `None` when the step was refused (an edge reversed and came
/// out longer than `ℓ_th`, or a face inverted: with the step pinned it cannot
/// be retried).
fn drive(gamma: f64, dt: f64) -> Option<(bool, bool, f64)> {
    let (_, mut p) = semi_implicit_params(dt);
    let Scheme::SemiImplicit(semi) = &mut p.scheme else {
        panic!("kind implicit is the semi-implicit step: {:?}", p.scheme)
    };
    semi.dt_min = dt;
    semi.dt_max = dt;
    semi.error_tol = 1e9;
    let mut t = spheroid::testkit::fixture50();
    let e = central_edge_in_no_triangle(&t);
    let ends = (t.mesh.edge(e).tail, t.mesh.edge(e).head);
    set_edge(&mut t, e, 3.0 * p.rearrangement.l_th, gamma);
    spheroid::mesh::validate(&t.mesh).unwrap();
    let mut sim = Simulation::new(t, 1);
    sim.start(&p);
    sim.tissue.edge_tension[e.idx()] = gamma;
    let before = (sim.tissue.mesh.pos(ends.0), sim.tissue.mesh.pos(ends.1));
    if let Err(err) = sim.step(&p) {
        let msg = err.to_string();
        assert!(msg.contains("reverse") || msg.contains("invert"), "{msg}");
        // Nothing moved.
        assert_eq!(sim.tissue.mesh.pos(ends.0), before.0);
        return None;
    }
    let reversed = sim.semi_implicit_reversed().contains(&e);
    let m = &sim.tissue.mesh;
    let same = m.edge_alive(e) && m.edge(e).tail == ends.0 && m.edge(e).head == ends.1;
    let l = if m.vertex_alive(ends.0) && m.vertex_alive(ends.1) {
        let d_old = before.1 - before.0;
        (m.pos(ends.1) - m.pos(ends.0)).dot(&d_old.normalize())
    } else {
        f64::NAN
    };
    spheroid::mesh::validate(m).unwrap();
    sim.check_state().unwrap();
    Some((reversed, !same && sim.counters.i_to_h >= 1, l))
}

#[test]
fn a_step_through_l_th_or_through_zero_length_ends_with_the_edge_rearranged() {
    // Tensions from weak to strong: the first that lands the edge below ℓ_th
    // without reversing, and the first that reverses it, must both end
    // rearranged with a valid mesh (drive validates).
    let dt = 2e-3;
    let mut below = None;
    let mut through = None;
    for k in 0..80 {
        let gamma = 8.0 * 1.02f64.powi(k);
        let Some((rev, rearranged, _)) = drive(gamma, dt) else {
            continue;
        };
        if rev && through.is_none() {
            through = Some((gamma, rearranged));
        } else if !rev && rearranged && below.is_none() {
            below = Some(gamma);
        }
        if through.is_some() && below.is_some() {
            break;
        }
    }
    let g_below = below.expect("no tension took the edge below l_th in one step");
    let (g_through, rearranged) = through.expect("no tension reversed the edge in one step");
    assert!(
        rearranged,
        "γ = {g_through}: the reversed edge was not rearranged"
    );
    assert!(g_below < g_through);
}

fn relaxing() -> (Tissue, EnergyParams) {
    spheroid::testkit::relaxing50()
}

fn max_deviation(a: &Tissue, b: &Tissue) -> f64 {
    a.mesh
        .vertices()
        .map(|v| (a.mesh.pos(v) - b.mesh.pos(v)).norm())
        .fold(0.0, f64::max)
}

/// The smooth case of `tests/implicit.rs`, with the default semi-implicit
/// step at fixed `dt` (bounds pinned, error control off, CG at its default
/// tolerance): the error against explicit Euler at `dt = 1e-5` falls linearly.
#[test]
fn the_default_step_converges_to_explicit_euler_at_first_order() {
    let (t0, p) = relaxing();
    let t_end = 0.2;
    let mut reference = t0.clone();
    let mut mech = Mechanics::new();
    let mut ex = Explicit::new();
    for _ in 0..20_000 {
        ex.step(&mut reference, &mut mech, &p, 1e-5).unwrap();
    }
    // (At dt = 1e-2 an edge of this relaxation would jump through zero
    // length in one step, which the step refuses; from 5e-3 on it does not.)
    let dts: [f64; 4] = [5e-3, 2.5e-3, 1.25e-3, 6.25e-4];
    let mut errs = Vec::new();
    for dt in dts {
        let mut t = t0.clone();
        let mut st = Stepper::new(semi_implicit::Params {
            dt_min: dt,
            dt_max: dt,
            error_tol: 1e9,
            // No rearrangements in this relaxation: no refusal of a step
            // that takes an edge through zero (ℓ_th out of reach), the same
            // merged blocks (merge · ℓ_th = 0.03), no edge or face
            // majorant.
            l_th: 1e3,
            merge: 3e-5,
            cone: 0.0,
            thin: 0.0,
            ..Default::default()
        });
        let mut ctl = ControllerState::default();
        for _ in 0..(t_end / dt).round() as usize {
            st.step(&mut t, &mut mech, &p, &mut ctl, dt).unwrap();
        }
        errs.push(max_deviation(&t, &reference));
    }
    let pts: Vec<(f64, f64)> = dts.iter().copied().zip(errs.iter().copied()).collect();
    let k = spheroid::experiments::compare::log_slope(&pts).unwrap_or(f64::NAN);
    eprintln!("max deviation {errs:?}, slope {k:.3}");
    assert!((0.8..=1.2).contains(&k), "slope {k}, errors {errs:?}");
    assert!(max_deviation(&t0, &reference) > 10.0 * errs[3]);
}

#[test]
fn the_controller_state_is_restored_on_resume_bit_for_bit() {
    let (_, mut p) = semi_implicit_params(1e-3);
    p.proliferation.k0 = 1.0;
    p.activity.sigma = 0.2;
    let mut sim = Simulation::new(spheroid::testkit::fixture50(), 3);
    sim.start(&p);
    for _ in 0..30 {
        sim.step(&p).unwrap();
    }
    let dt = sim.next_dt().unwrap();
    assert!(
        dt > 0.0 && dt != 1e-3,
        "the controller did not move dt: {dt}"
    );
    // As `RunState::checkpoint` does: the run goes on from a fresh layout,
    // as its resumption does.
    sim.forget_layout();
    let bytes = spheroid::io::checkpoint::encode(&sim).unwrap();
    let mut resumed: Simulation =
        spheroid::io::checkpoint::decode(&bytes, std::path::Path::new("mem")).unwrap();
    // As `RunState::load` does: the face classes are not stored.
    spheroid::biology::classify_faces(&mut resumed.tissue, 1);
    assert_eq!(resumed.next_dt(), Some(dt));
    for _ in 0..20 {
        sim.step(&p).unwrap();
        resumed.step(&p).unwrap();
    }
    assert_eq!(sim.tissue.time.to_bits(), resumed.tissue.time.to_bits());
    assert_eq!(
        sim.next_dt().map(f64::to_bits),
        resumed.next_dt().map(f64::to_bits)
    );
    let same = sim
        .tissue
        .mesh
        .positions()
        .iter()
        .zip(resumed.tissue.mesh.positions())
        .all(|(a, b)| {
            a.x.to_bits() == b.x.to_bits()
                && a.y.to_bits() == b.y.to_bits()
                && a.z.to_bits() == b.z.to_bits()
        });
    assert!(same, "the resumed trajectory differs");
    assert_eq!(sim.counters, resumed.counters);
}

/// The direct step's matrix (`StepMatrix::fill_within`): inside a cluster
/// every piece of `B` (edges and the Gauss–Newton areas of the faces that
/// touch it); at a vertex whose faces touch no cluster only its edge pieces
/// on the diagonal; between clusters nothing (the explicit part).
#[test]
fn the_direct_matrix_keeps_b_inside_clusters_and_the_edge_diagonal_elsewhere() {
    let t = small();
    let p = EnergyParams::default();
    let pieces = Pieces::default();
    let (lay, full) = assemble(&t, &p, pieces);
    let (_, edges_only) = assemble(
        &t,
        &p,
        Pieces {
            area: false,
            ..pieces
        },
    );
    let (_, ends) = lay.edges();
    let n = lay.vertices().len();
    // One cluster: the two ends of edge 0.
    let [a, b] = ends[0];
    let mut roots: Vec<u32> = (0..n as u32).collect();
    roots[a.max(b) as usize] = a.min(b);
    let mut mat = StepMatrix::default();
    mat.fill_within(&lay, &t, &p, pieces, Some(&roots));
    let close = |x: nalgebra::Matrix3<f64>, y: nalgebra::Matrix3<f64>| {
        (x - y).amax() <= 1e-12 * (1.0 + y.amax())
    };
    for (i, j) in [(a, a), (b, b), (a, b), (b, a)] {
        assert!(
            close(mat.b_block(&lay, i, j), full.b_block(&lay, i, j)),
            "block ({i}, {j}) of the cluster differs from B's"
        );
    }
    // A vertex none of whose faces holds a or b, and one of its edges.
    let faces_of = |d: u32| -> Vec<spheroid::mesh::FaceId> {
        let v = lay.vertices()[d as usize];
        t.mesh
            .faces()
            .filter(|&f| t.mesh.face_vertices(f).contains(&v))
            .collect()
    };
    let va = lay.vertices()[a as usize];
    let vb = lay.vertices()[b as usize];
    let far = (0..n as u32)
        .find(|&d| {
            faces_of(d).iter().all(|&f| {
                let vs = t.mesh.face_vertices(f);
                !vs.contains(&va) && !vs.contains(&vb)
            })
        })
        .expect("a vertex away from the cluster");
    assert!(close(
        mat.b_block(&lay, far, far),
        edges_only.b_block(&lay, far, far)
    ));
    assert!(full.b_block(&lay, far, far) != edges_only.b_block(&lay, far, far));
    let (k, _) = ends
        .iter()
        .enumerate()
        .find(|(_, e)| e.contains(&far))
        .unwrap();
    let [c, d] = ends[k];
    assert_eq!(mat.b_block(&lay, c, d), nalgebra::Matrix3::zeros());
    assert!(full.b_block(&lay, c, d) != nalgebra::Matrix3::zeros());
}

/// The direct step's own assembly (`semi_implicit::Direct`, no `B` pattern)
/// equals the reference assembly `fill_within` block for block, and its
/// solve — Woodbury with `S` by CG or by its Cholesky — equals the dense
/// inverse of `I/dt + D + 2κGGᵀ` (to CG's tolerance; to rounding with the
/// Cholesky), with clusters of several vertices.
/// One `Direct` goes through several partitions of the same layout (its
/// partition's part of the pattern rebuilt, the layout's kept): clusters of
/// two and more vertices, a chain of four whose end cells share no vertex
/// (entries of `S` outside the vertex-sharing pattern), every vertex alone,
/// and the first again.
#[test]
fn the_direct_solve_equals_the_dense_inverse_of_its_matrix() {
    let t = small();
    let p = EnergyParams::default();
    // Half the faces (those narrower than the median width) with the area's
    // majorant.
    let mut widths: Vec<f64> = t
        .mesh
        .faces()
        .map(|f| {
            let v: Vec<Vec3> = t
                .mesh
                .face_vertices(f)
                .iter()
                .map(|&v| t.mesh.positions()[v.idx()])
                .collect();
            let n = v.len();
            let area: Vec3 = (0..n).map(|k| v[k].cross(&v[(k + 1) % n])).sum();
            let longest = (0..n)
                .map(|k| (v[(k + 1) % n] - v[k]).norm())
                .fold(0.0, f64::max);
            area.norm() / longest
        })
        .collect();
    widths.sort_by(f64::total_cmp);
    let pieces = Pieces {
        cone_below: 0.01,
        thin_below: widths[widths.len() / 2],
        ..Pieces::default()
    };
    let mut lay = Layout::default();
    lay.update(&t);
    let (_, ends) = lay.edges();
    let n = lay.vertices().len();
    fn find(p: &mut [u32], x: u32) -> u32 {
        if p[x as usize] == x {
            x
        } else {
            let r = find(p, p[x as usize]);
            p[x as usize] = r;
            r
        }
    }
    // The roots of the clusters joined by the given edges.
    let partition = |edges: &[usize]| -> Vec<u32> {
        let mut parent: Vec<u32> = (0..n as u32).collect();
        for &k in edges {
            let [a, b] = ends[k];
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            parent[ra.max(rb) as usize] = ra.min(rb);
        }
        (0..n as u32).map(|i| find(&mut parent, i)).collect()
    };
    // Three clusters: the ends of edges 0 and 1 (merged if they share a
    // vertex) and of a third edge far from them.
    let first = partition(&[0, 1, ends.len() / 2]);
    // A chain of three edges a–b–c–d.
    let chain = {
        let next = |k: usize, at: u32| {
            (0..ends.len())
                .find(|&j| j != k && ends[j].contains(&at))
                .unwrap()
        };
        let e0 = ends.len() / 3;
        let [_, b] = ends[e0];
        let e1 = next(e0, b);
        let c = if ends[e1][0] == b {
            ends[e1][1]
        } else {
            ends[e1][0]
        };
        let e2 = next(e1, c);
        partition(&[e0, e1, e2])
    };
    let lone: Vec<u32> = (0..n as u32).collect();
    let mut mat = StepMatrix::default();
    mat.fill_g(&lay, &t, &p);
    let g = mat.dense_g(&lay);
    let mut direct = semi_implicit::Direct::default();
    let mut nnz_s = Vec::new();
    for (name, roots) in [
        ("three clusters", &first),
        ("a chain", &chain),
        ("every vertex alone", &lone),
        ("three clusters again", &first),
    ] {
        let multi = (0..n).filter(|&i| roots[i] as usize != i).count();
        assert!(
            name == "every vertex alone" || multi >= 2,
            "{name}: the test needs clusters"
        );
        let builds = direct.pattern_builds;
        direct.assemble(&lay, &mat, &t, &p, pieces, roots);
        assert_eq!(direct.pattern_builds, builds + 1, "{name}");
        nnz_s.push(direct.nnz_s());
        let mut reference = StepMatrix::default();
        reference.fill_within(&lay, &t, &p, pieces, Some(roots));
        let close = |x: nalgebra::Matrix3<f64>, y: nalgebra::Matrix3<f64>| {
            (x - y).amax() <= 1e-12 * (1.0 + y.amax())
        };
        for i in 0..n as u32 {
            for j in 0..n as u32 {
                if roots[i as usize] == roots[j as usize] {
                    assert!(
                        close(direct.block(i, j), reference.b_block(&lay, i, j)),
                        "{name}: block ({i}, {j}) differs from fill_within's"
                    );
                } else {
                    assert_eq!(direct.block(i, j), nalgebra::Matrix3::zeros(), "{name}");
                }
            }
        }
        let d = reference.dense_b(&lay);
        for dt in [1e-3, 3e-2] {
            let m =
                &d + &g * g.transpose() * (2.0 * p.kappa_v) + DMatrix::identity(3 * n, 3 * n) / dt;
            let r = DVector::from_fn(3 * n, |i, _| ((i * 37 % 11) as f64 - 5.0) * 0.1);
            let want = m.clone().cholesky().unwrap().solve(&r);
            for (solver, tol) in [(SSolver::Cg, 1e-6), (SSolver::Cholesky, 1e-10)] {
                direct.factor(&lay, 1.0 / dt, solver).unwrap();
                let mut z = vec![0.0; 3 * n];
                let it = direct
                    .apply(&lay, &mat, r.as_slice(), &mut z)
                    .expect("S is solved");
                assert_eq!(it > 0, solver == SSolver::Cg);
                let err = (DVector::from_vec(z) - &want).amax() / want.amax();
                assert!(
                    err < tol,
                    "{name}, {solver:?}: relative error {err:.2e} at dt = {dt}"
                );
            }
        }
    }
    // The chain couples cells that share no vertex: S has entries beyond
    // the vertex-sharing pattern (every vertex alone).
    assert!(nnz_s[1] > nnz_s[2], "nnz(S): {nnz_s:?}");
    assert_eq!(nnz_s[0], nnz_s[3]);
    // The thin faces' majorant is in the compared blocks.
    let mut plain = StepMatrix::default();
    let without = Pieces {
        thin_below: 0.0,
        ..pieces
    };
    plain.fill_within(&lay, &t, &p, without, Some(&first));
    let mut with = StepMatrix::default();
    with.fill_within(&lay, &t, &p, pieces, Some(&first));
    assert!((0..n as u32).any(|i| with.b_block(&lay, i, i) != plain.b_block(&lay, i, i)));
}

/// `S`'s Cholesky keeps its symbolic analysis across a rearrangement: after
/// an I → H (the two cells at the ends of the edge now touch, and the new
/// triangle's vertices form a cluster of `D`), the pattern of `S` has
/// changed but lies inside the kept two-ring, so no analysis is redone; the
/// factor on the kept analysis solves as a fresh analysis's does, to
/// rounding, and both as the dense inverse.
#[test]
fn after_a_rearrangement_the_kept_analysis_factors_s_as_a_fresh_one_does() {
    let mut t = spheroid::testkit::fixture50();
    let p = EnergyParams::default();
    let pieces = Pieces {
        cone_below: 0.01,
        ..Pieces::default()
    };
    let merge = 0.03;
    // The step's partition: the vertices joined by edges shorter than 3 ℓ_th.
    let setup = |t: &Tissue| {
        let mut lay = Layout::default();
        lay.update(t);
        let mut mat = StepMatrix::default();
        mat.fill_g(&lay, t, &p);
        let (_, ends) = lay.edges();
        let pos = |d: u32| t.mesh.pos(lay.vertices()[d as usize]);
        let mut roots = Vec::new();
        semi_implicit::clusters::cluster_roots(
            lay.vertices().len(),
            ends,
            |k| (pos(ends[k][1]) - pos(ends[k][0])).norm() < merge,
            &mut roots,
        );
        (lay, mat, roots)
    };
    let shift = 1.0 / 3e-3;
    let (lay, mat, roots) = setup(&t);
    let mut kept = semi_implicit::Direct::default();
    kept.assemble(&lay, &mat, &t, &p, pieces, &roots);
    kept.factor(&lay, shift, SSolver::Cholesky).unwrap();
    assert_eq!(kept.analyses(), 1);
    let nnz_s = kept.nnz_s();
    rearrange_centre(&mut t);
    let (lay, mat, roots) = setup(&t);
    let multi = (0..roots.len()).filter(|&i| roots[i] as usize != i).count();
    assert!(multi >= 2, "the new triangle is no cluster");
    kept.assemble(&lay, &mat, &t, &p, pieces, &roots);
    kept.factor(&lay, shift, SSolver::Cholesky).unwrap();
    assert_ne!(kept.nnz_s(), nnz_s, "the pattern of S did not change");
    assert_eq!(
        kept.analyses(),
        1,
        "the rearrangement needed a new analysis"
    );
    assert_eq!(kept.factorizations(), 2);
    let mut fresh = semi_implicit::Direct::default();
    fresh.assemble(&lay, &mat, &t, &p, pieces, &roots);
    fresh.factor(&lay, shift, SSolver::Cholesky).unwrap();
    assert_eq!(fresh.analyses(), 1);
    let n = lay.n_unknowns();
    let mut reference = StepMatrix::default();
    reference.fill_within(&lay, &t, &p, pieces, Some(&roots));
    let g = mat.dense_g(&lay);
    let m = reference.dense_b(&lay)
        + &g * g.transpose() * (2.0 * p.kappa_v)
        + DMatrix::identity(n, n) * shift;
    let chol = m.cholesky().unwrap();
    for k in 0..3 {
        let r = DVector::from_fn(n, |i, _| (((i + 7 * k) * 37 % 11) as f64 - 5.0) * 0.1);
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        kept.apply(&lay, &mat, r.as_slice(), &mut a).unwrap();
        fresh.apply(&lay, &mat, r.as_slice(), &mut b).unwrap();
        let (a, b) = (DVector::from_vec(a), DVector::from_vec(b));
        let scale = b.amax();
        assert!(
            (&a - &b).amax() <= 1e-12 * scale,
            "kept and fresh analyses differ by {:.2e} (scale {scale:.2e})",
            (&a - &b).amax()
        );
        let want = chol.solve(&r);
        assert!((&a - &want).amax() <= 1e-9 * want.amax());
    }
}

/// I → H on an interior edge in no triangle, the tissue's layers and new
/// elements brought up to date, the mesh validated.
fn rearrange_centre(t: &mut Tissue) {
    let e = central_edge_in_no_triangle(t);
    let r = spheroid::rewrite::i_to_h(&mut t.mesh, e, 1e-3).unwrap();
    spheroid::biology::update_layers(t, 1);
    t.adopt_edges(&r.new_edges, |_, _| 1.0);
    t.adopt_faces(&[r.triangle]);
    spheroid::mesh::validate(&t.mesh).unwrap();
}

/// The interior edge in no triangle (three faces, none a triangle) whose tail
/// is nearest the tissue's centre: far from the surface.
fn central_edge_in_no_triangle(t: &spheroid::tissue::Tissue) -> spheroid::mesh::EdgeId {
    let centre = spheroid::geometry::tissue_centre(&t.mesh);
    t.mesh
        .edges()
        .filter(|&e| {
            t.mesh.edge_faces(e).len() == 3
                && t.mesh
                    .edge_faces(e)
                    .iter()
                    .all(|&f| t.mesh.face_edges(f).len() > 3)
        })
        .min_by(|&a, &b| {
            let d = |e| (t.mesh.pos(t.mesh.edge(e).tail) - centre).norm();
            d(a).total_cmp(&d(b))
        })
        .unwrap()
}

/// The stepper's timers split a step whose topology changed: the layout is
/// built again only after a rearrangement (`layouts`), and the time of the
/// rebuilds (`topology_s`) is apart from the assembly's; the parts add up to
/// no more than the step.
#[test]
fn the_layout_is_built_again_only_after_a_change_of_topology() {
    let mut t = spheroid::testkit::fixture50();
    let p = EnergyParams::default();
    let mut st = Stepper::new(semi_implicit::Params::default());
    let mut mech = Mechanics::new();
    let mut ctl = ControllerState::default();
    let clock = semi_implicit::now();
    for _ in 0..3 {
        st.step(&mut t, &mut mech, &p, &mut ctl, 1e-3).unwrap();
    }
    assert_eq!(st.stats().layouts, 1, "a step on the same topology rebuilt");
    rearrange_centre(&mut t);
    let before = *st.stats();
    st.step(&mut t, &mut mech, &p, &mut ctl, 1e-3).unwrap();
    let s = *st.stats();
    let elapsed = semi_implicit::now() - clock;
    assert_eq!(s.layouts, 2, "the rearranged tissue kept the old layout");
    assert!(s.topology_s > before.topology_s);
    let parts = s.forces_s
        + s.topology_s
        + s.assembly_s
        + s.precond_s
        + s.symbolic_s
        + s.factor_s
        + s.solve_s
        + s.checks_s;
    assert!(
        s.assembly_s > 0.0 && parts <= elapsed,
        "parts {parts} s, steps {elapsed} s"
    );
}
