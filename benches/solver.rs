//! One semi-implicit step (the error-controlled step at its controller's
//! step, from a warmed-up state) on a relaxed generated 500-cell spheroid,
//! with `S` solved by CG and by the Cholesky on its kept analysis, at the
//! published volume stiffness and two stiff ones; and one explicit step on
//! the same tissue. `spheroid bench-solver` measures the same against size
//! with the step's parts.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::integrate::semi_implicit::{self, ControllerState, SSolver, Stepper};
use spheroid::integrate::Explicit;

fn bench_solver(c: &mut Criterion) {
    let mut g = c.benchmark_group("semi_implicit_step_500cells");
    g.sample_size(20);
    let p0 = EnergyParams::default();
    let mesh = spheroid::init::generate(500, 1).expect("generate");
    let mut t = spheroid::biology::new_tissue(mesh, 1.0, 1);
    spheroid::integrate::relax(&mut t, &p0, 1e-3, 0.2).expect("relax");
    for kappa_v in [1e2, 1e4, 1e6] {
        let p = EnergyParams { kappa_v, ..p0 };
        for s_solver in [SSolver::Cg, SSolver::Cholesky] {
            let mut st = Stepper::new(semi_implicit::Params {
                s_solver,
                ..Default::default()
            });
            let (mut tt, mut mech, mut ctl) =
                (t.clone(), Mechanics::new(), ControllerState::default());
            for _ in 0..10 {
                st.step(&mut tt, &mut mech, &p, &mut ctl, 1e-3)
                    .expect("warm-up step");
            }
            let id = BenchmarkId::new(
                format!("{s_solver:?}").to_lowercase(),
                format!("kappa{kappa_v:e}"),
            );
            // Every sample from the warmed-up state (the stepper's caches
            // kept, as in a run).
            g.bench_function(id, |b| {
                b.iter_batched(
                    || (tt.clone(), ctl.clone()),
                    |(mut x, mut c)| st.step(&mut x, &mut mech, &p, &mut c, 1e-3).expect("step"),
                    criterion::BatchSize::SmallInput,
                )
            });
        }
    }
    let mut ex = Explicit::new();
    let mut mech = Mechanics::new();
    g.bench_function("explicit", |b| {
        b.iter_batched(
            || t.clone(),
            |mut x| ex.step(&mut x, &mut mech, &p0, 1e-7).expect("step"),
            criterion::BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench_solver);
criterion_main!(benches);
