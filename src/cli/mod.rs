//! The command-line program (docs/commands.md).
//!
//! Errors: bad input (configuration, mesh file, arguments) exits with code 2
//! and a one-line message naming the file and the problem; any other failure
//! exits with code 1, also with a message. No panic reaches a user.

mod bench;
mod commands;
mod compare;
mod ensemble;
mod progress;
mod start;
mod study;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

pub use progress::Progress;

/// A failure at the command line: bad input (exit 2) or anything else (exit 1).
#[derive(Debug)]
pub enum Failure {
    Input(anyhow::Error),
    Other(anyhow::Error),
}

impl Failure {
    /// The process exit code: 2 for bad input, 1 for anything else (the
    /// one place the codes are chosen).
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Input(_) => 2,
            Failure::Other(_) => 1,
        }
    }

    pub fn input(e: impl Into<anyhow::Error>) -> Self {
        Failure::Input(e.into())
    }
    pub fn other(e: impl Into<anyhow::Error>) -> Self {
        Failure::Other(e.into())
    }
    /// A library error, as bad input when it says it is the input's fault.
    pub fn of<E: InputFault>(e: E) -> Self {
        if e.is_input() {
            Failure::input(e)
        } else {
            Failure::other(e)
        }
    }
}

/// The library's errors that tell bad input from other failures.
pub trait InputFault: std::error::Error + Send + Sync + 'static {
    /// Whether the input (a file, a key, a folder) is at fault.
    fn is_input(&self) -> bool;
}

macro_rules! input_fault {
    ($($t:ty),*) => {$(
        impl InputFault for $t {
            fn is_input(&self) -> bool {
                <$t>::is_input(self)
            }
        }
    )*};
}
input_fault!(
    spheroid::start::StartError,
    spheroid::run::AnalyzeError,
    spheroid::analysis::movie::MovieError,
    spheroid::study::RunOneError
);

impl From<spheroid::io::config::ConfigError> for Failure {
    fn from(e: spheroid::io::config::ConfigError) -> Self {
        Failure::Input(e.into())
    }
}

impl From<spheroid::io::InputError> for Failure {
    fn from(e: spheroid::io::InputError) -> Self {
        Failure::Input(e.into())
    }
}

#[derive(Parser, Debug)]
#[command(
    name = "spheroid",
    version,
    about = "A fast 3D vertex-model simulator for growing tumor spheroids",
    long_about = "A fast 3D vertex-model simulator for growing tumor spheroids.\n\n\
        Cells are polyhedra with a free outer surface; they grow and divide by a graph \
        rewrite of the mesh, rearrange by 3D topological transitions (I→H, H→I) and feel \
        active, fluctuating edge tensions. The model, every configuration key, command and output file \
        are described in the docs/ folder of the source (docs/model.md, docs/configuration.md, \
        docs/commands.md, docs/outputs.md)."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run one simulation (with no CONFIG: the built-in default, configs/default.toml).
    Run {
        /// A TOML configuration file (keys of configs/default.toml; missing keys take the defaults).
        config: Option<PathBuf>,
        /// The run's output folder (must not exist yet, or be empty).
        #[arg(long)]
        out: PathBuf,
        /// Override a configuration key: --set mechanics.gamma_lni=9 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Worker threads for the force evaluation (results do not depend on it).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// Continue a run from its last checkpoint.
    Resume {
        /// The run's folder.
        dir: PathBuf,
        /// Worker threads for the force evaluation.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// Generate a disordered aggregate of about N cells.
    Init {
        /// Number of cells wanted (the generator usually gives exactly N; a few percent off at tens of cells).
        #[arg(long)]
        cells: usize,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output mesh (.vt3d or .vtu).
        #[arg(long)]
        out: PathBuf,
        /// Write the aggregate as generated, without relaxing it to rest.
        #[arg(long)]
        no_relax: bool,
        /// Rest criterion: the largest vertex force after relaxation
        /// (default: `mesh.relax_max_force` of the default configuration, 0.5).
        #[arg(long, value_name = "F")]
        max_force: Option<f64>,
        /// Worker threads for the relaxation's force evaluation (the mesh does not depend on it).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// No progress output during the relaxation.
        #[arg(long)]
        quiet: bool,
    },
    /// Relax a mesh to mechanical rest (the model's step with growth, division
    /// and fluctuations off, rearrangements on) and write it.
    Relax {
        /// The mesh (.vt3d or .vtu).
        mesh: PathBuf,
        /// A configuration for the mechanical parameters.
        config: Option<PathBuf>,
        /// Override a configuration key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// The relaxed mesh (.vt3d or .vtu).
        #[arg(long)]
        out: PathBuf,
        /// Rest criterion: the largest vertex force (default: `mesh.relax_max_force`).
        #[arg(long, value_name = "F")]
        max_force: Option<f64>,
        /// Worker threads for the relaxation's force evaluation (the mesh does not depend on it).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// No progress output during the relaxation.
        #[arg(long)]
        quiet: bool,
    },
    /// Evaluate energy and forces of a mesh once (no dynamics).
    Forces {
        /// The mesh (.vt3d or .vtu).
        mesh: PathBuf,
        /// A configuration for the mechanical parameters.
        config: Option<PathBuf>,
        /// Override a configuration key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// The forces table (CSV: vertex,fx,fy,fz).
        #[arg(long)]
        out: PathBuf,
    },
    /// Convert a mesh between .vt3d and .vtu (by extension).
    Convert { input: PathBuf, output: PathBuf },
    /// A parameter grid × replicas: expand a sweep file into run folders and run them (locally with --jobs, one --shard, or as a Slurm job array with --slurm). Re-running resumes.
    Sweep(study::SweepArgs),
    /// Aggregate a sweep's finished runs: DIR/collected.csv (mean and std per grid point), runs.csv, sides.csv and plots/*.svg.
    Collect(study::CollectArgs),
    /// Semi-implicit against explicit Euler from the same start (same seed) over a list of dt: DIR/compare.csv (deviations from an explicit reference, energy and v deviations, times, steps, factorizations), DIR/compare.svg (log-log) and DIR/time_to_solution.csv.
    Compare(compare::CompareArgs),
    /// Integrators compared on ensemble statistics: R replicas per method (KIND:DT) from one start, explicit Euler at dt = 1e-3 the reference; DIR/ensemble.csv, ensemble.md (mean ± SE of final v, S, time to target, I→H, H→I and division rates, surface side numbers; equal within 2 combined SE), ensemble.svg, summary.json. Re-running resumes.
    Ensemble(ensemble::EnsembleArgs),
    /// Semi-implicit solver cost against spheroid size: DIR/bench_solver.csv (unknowns, nnz(A), nnz(L), assembly, symbolic, numeric and solve times, peak memory, explicit step time) and DIR/bench_solver.svg.
    BenchSolver(bench::BenchArgs),
    /// An animated movie of a run from its snapshots: RUN/movie_<view>.gif, and an MP4 (H.264) beside it when ffmpeg is on the PATH.
    Movie(MovieArgs),
    /// Measurements and pictures from a run's output.
    Analyze {
        /// The run's folder.
        dir: PathBuf,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
}

/// `spheroid movie RUN`.
#[derive(clap::Args, Debug)]
pub struct MovieArgs {
    /// The run's folder.
    pub dir: PathBuf,
    /// The views: outside, cut (the cells below the centre), section (the central cross-section) or all three side by side.
    #[arg(long, default_value = "all")]
    pub view: spheroid::analysis::movie::MovieView,
    /// Frames (snapshots) per second.
    #[arg(long, default_value_t = 10)]
    pub fps: u32,
    /// Side of each view's square panel, px.
    #[arg(long, default_value_t = 360)]
    pub size: u32,
    /// The GIF's path (default RUN/movie_<view>.gif); the MP4 goes beside it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

/// Run the program; returns the process exit code.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match commands::dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            let (Failure::Input(e) | Failure::Other(e)) = &f;
            eprintln!("error: {}", one_line(e));
            ExitCode::from(f.exit_code())
        }
    }
}

fn one_line(e: &anyhow::Error) -> String {
    let mut s = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !s.contains(&c) {
            s.push_str(": ");
            s.push_str(&c);
        }
    }
    s.replace('\n', " ")
}
