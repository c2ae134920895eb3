//! The start of a run at the command line: the library's
//! [`spheroid::start`] on a command's pool, with a progress bar, its errors
//! as bad input or failures, and `start.json` written into the run folder.

use super::{Failure, Progress};
use anyhow::{anyhow, Context};
use spheroid::io::config::Config;
use spheroid::io::output::RunFolder;
use spheroid::mesh::Mesh;
use spheroid::relax::{RelaxError, RelaxReport};

/// Where a relaxation of a start runs and whether it shows its progress
/// (the runs of a sweep, a study or an ensemble relax their own starts
/// silently, on their own thread).
pub struct RelaxHow<'a> {
    /// The pool of a command's `--threads` (`None`: on the caller's thread).
    pub pool: Option<&'a rayon::ThreadPool>,
    pub quiet: bool,
}

impl RelaxHow<'_> {
    pub const SILENT: RelaxHow<'static> = RelaxHow {
        pool: None,
        quiet: true,
    };

    /// Run `f(parallel, bar)` on the pool with a progress bar of the
    /// relaxation time.
    fn install<T: Send>(&self, f: impl FnOnce(bool, &mut Progress) -> T + Send) -> T {
        let total = (spheroid::relax::RelaxOptions::default().max_time * 1e3).round() as u64;
        let mut bar = Progress::new(total, "× 10⁻³ τ relaxed", self.quiet);
        let parallel = self.pool.is_some_and(|p| p.current_num_threads() > 1);
        match self.pool {
            Some(pool) => pool.install(|| f(parallel, &mut bar)),
            None => f(parallel, &mut bar),
        }
    }
}

/// The starting tissue of a configuration (see [`spheroid::start::initial_mesh`]).
pub fn initial_mesh(cfg: &Config) -> Result<Mesh, Failure> {
    initial_mesh_with_report(cfg, &RelaxHow::SILENT).map(|(m, _)| m)
}

/// [`initial_mesh`] with the relaxation's report (`None`: a mesh file, or
/// `mesh.relax = false`).
pub fn initial_mesh_with_report(
    cfg: &Config,
    how: &RelaxHow<'_>,
) -> Result<(Mesh, Option<RelaxReport>), Failure> {
    how.install(|parallel, bar| spheroid::start::initial_mesh(cfg, parallel, bar))
        .map_err(Failure::of)
}

/// Relax a mesh to rest under the mechanics of `cfg` on the pool of `how`.
pub fn relax_mesh(
    m: Mesh,
    cfg: &Config,
    max_force: f64,
    how: &RelaxHow<'_>,
) -> Result<(Mesh, RelaxReport), Failure> {
    how.install(|parallel, bar| spheroid::start::relax(m, cfg, max_force, parallel, bar))
        .map_err(|e| match e {
            RelaxError::Option { .. } => Failure::input(anyhow!("--max-force: {e}")),
            e => Failure::other(anyhow!("relaxing the aggregate: {e}")),
        })
}

/// `start.json` of a new run in `folder` ([`spheroid::start::start_record`]).
pub fn write_start(
    cfg: &Config,
    m: &Mesh,
    report: Option<RelaxReport>,
    folder: &RunFolder,
) -> Result<(), Failure> {
    let start = spheroid::start::start_record(cfg, m, report);
    spheroid::start::write_record(folder, &start)
        .with_context(|| {
            let file = folder.path(spheroid::start::START_FILE);
            format!("{}: cannot write", file.display())
        })
        .map_err(Failure::Other)
}
