//! `spheroid sweep` and `spheroid collect` (the library side is [`spheroid::study`]).
//!
//! A sweep writes one folder per run (`DIR/POINT/repNN/config.toml`, the
//! resolved configuration with the run's derived seed) and `DIR/sweep.json`,
//! then runs the simulations that are not finished yet, `--jobs` at a time.
//! Each simulation is a child process of this same program
//! (`spheroid sweep --run-one FOLDER`, an internal flag), so a crash or an
//! out-of-memory kill of one run cannot take the others down; its output goes
//! to `FOLDER/log.txt`. A child is the library's one-run worker
//! ([`spheroid::study::run_one`]): it starts the run from `config.toml`, or
//! resumes it from its checkpoint when there is one (starting over, which
//! gives the same run, if the checkpoint cannot be read), and writes the same
//! files as `spheroid run`. The folders are prepared, and the runs still to do
//! chosen, by the library too ([`spheroid::study::folders`]). A failed run
//! gets `FOLDER/failed.txt` with the reason; the sweep goes on and exits with
//! code 1 at the end if any run failed.
//! Re-running the same command skips finished runs (and failed ones unless
//! `--retry-failed`) and resumes the rest.

use super::{Failure, Progress};
use anyhow::{anyhow, Context};
use spheroid::io::config::Config;
use spheroid::study::collect::{run_result, FAILED};
use spheroid::study::slurm::{sbatch_script, SlurmOptions};
use spheroid::study::{
    parse_shard, pending, record_failure, shard_indices, Pending, PrepareError, RunStatus, Sweep,
    Worked,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Proc, Stdio};
use std::time::{Duration, Instant};

/// Options of `spheroid sweep`.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// The sweep file (TOML): `replicas`, `[base]` (a run configuration), `[grid]` (dotted keys → lists; their Cartesian product), optional `[[point]]` extra points and `[collect] x = KEY`.
    #[arg(required_unless_present = "run_one")]
    pub sweep: Option<PathBuf>,
    /// The sweep's output folder: one folder per run (POINT/repNN) and sweep.json. Running the same command again resumes the sweep.
    #[arg(long, required_unless_present = "run_one")]
    pub out: Option<PathBuf>,
    /// Simulations run at once, each in its own process (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run only shard I of N (0 ≤ I < N): every N-th run of the expanded list from the I-th on. Shards are disjoint and cover the sweep.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Write a Slurm job-array script (DIR/slurm/sweep.sbatch; one shard per array task) and submit it with sbatch; prints the job id.
    #[arg(long)]
    pub slurm: bool,
    /// With --slurm: the partition (sbatch --partition).
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// With --slurm: each array task's time limit (sbatch --time, e.g. 12:00:00).
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// With --slurm: each array task's memory (sbatch --mem, e.g. 4G).
    #[arg(long, requires = "slurm")]
    pub mem: Option<String>,
    /// With --slurm: CPUs per array task; a task runs that many simulations at once.
    #[arg(long, requires = "slurm", default_value_t = 1)]
    pub cpus_per_task: usize,
    /// With --slurm: the number of array tasks (default: one per 8 runs).
    #[arg(long, requires = "slurm")]
    pub tasks: Option<usize>,
    /// With --slurm: write the script but do not submit it.
    #[arg(long, requires = "slurm")]
    pub no_submit: bool,
    /// Only write the run folders and sweep.json; run nothing.
    #[arg(long)]
    pub expand_only: bool,
    /// Run again the runs that failed before (by default they are skipped).
    #[arg(long)]
    pub retry_failed: bool,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
    /// Internal: run the one simulation in this folder (what the sweep's worker processes do).
    #[arg(long, hide = true, value_name = "FOLDER")]
    pub run_one: Option<PathBuf>,
}

/// Options of `spheroid collect`.
#[derive(clap::Args, Debug)]
pub struct CollectArgs {
    /// The sweep's output folder (with sweep.json).
    pub dir: PathBuf,
    /// No summary on standard error.
    #[arg(long)]
    pub quiet: bool,
}

pub fn sweep(a: SweepArgs) -> Result<(), Failure> {
    if let Some(folder) = &a.run_one {
        return run_one(folder);
    }
    let (Some(file), Some(out)) = (a.sweep.as_deref(), a.out.as_deref()) else {
        return Err(Failure::input(anyhow!(
            "sweep: a sweep file and --out DIR are needed"
        )));
    };
    let sweep = Sweep::load(file).map_err(Failure::input)?;
    let runs = sweep.runs();
    let shard = a
        .shard
        .as_deref()
        .map(parse_shard)
        .transpose()
        .map_err(|e| Failure::input(anyhow!(e)))?;
    if a.slurm && shard.is_some() {
        return Err(Failure::input(anyhow!(
            "--slurm and --shard: the job array makes the shards itself"
        )));
    }
    let selected: Vec<usize> = match shard {
        Some((i, n)) => shard_indices(runs.len(), i, n),
        None => (0..runs.len()).collect(),
    };
    prepare(&sweep, out, &selected)?;
    if a.slurm {
        return submit(&a, file, out, runs.len());
    }
    if a.expand_only {
        if !a.quiet {
            eprintln!(
                "{}: {} points × {} replicas: {} run folders written",
                out.display(),
                sweep.points.len(),
                sweep.replicas,
                selected.len()
            );
        }
        return Ok(());
    }
    let jobs = match a.jobs {
        Some(0) => return Err(Failure::input(anyhow!("--jobs: must be at least 1"))),
        Some(j) => j,
        None => std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
    };
    let folders: Vec<String> = selected.iter().map(|&i| runs[i].folder.clone()).collect();
    run_local(out, &folders, jobs, a.retry_failed, a.quiet, "sweep")
}

/// The library's folder preparation, its refusals as bad input.
fn prepare(sweep: &Sweep, out: &Path, selected: &[usize]) -> Result<(), Failure> {
    spheroid::study::prepare(sweep, out, selected).map_err(prepare_failure)
}

/// A run's `config.toml` ([`spheroid::study::write_run_config`]).
pub(super) fn write_run_config(
    path: &Path,
    config: &Config,
    accept_equivalent: bool,
    differs: &str,
) -> Result<(), Failure> {
    spheroid::study::write_run_config(path, config, accept_equivalent, differs)
        .map_err(prepare_failure)
}

fn prepare_failure(e: PrepareError) -> Failure {
    if e.is_input() {
        Failure::input(anyhow!("{e}; choose another --out"))
    } else {
        Failure::other(e)
    }
}

pub(super) fn write(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    spheroid::io::write_durably(path, bytes)
        .with_context(|| format!("{}: cannot write", path.display()))
        .map_err(Failure::Other)
}

fn exe() -> Result<PathBuf, Failure> {
    std::env::current_exe()
        .context("cannot find this program's executable to start the runs")
        .map_err(Failure::Other)
}

/// The reason a child failed: the last `error:` line of its log.
fn reason_from_log(log: &Path) -> Option<String> {
    let text = std::fs::read_to_string(log).ok()?;
    text.lines()
        .rev()
        .find_map(|l| l.strip_prefix("error: "))
        .map(str::to_string)
}

struct Running {
    folder: String,
    child: Child,
}

/// Run the pending runs of `folders` (relative to `out`), `jobs` at a time, each
/// in a child process `spheroid WORKER --run-one FOLDER` (`sweep` or `ensemble`).
pub(super) fn run_local(
    out: &Path,
    folders: &[String],
    jobs: usize,
    retry_failed: bool,
    quiet: bool,
    worker: &str,
) -> Result<(), Failure> {
    let exe = exe()?;
    let Pending {
        mut queue,
        finished: before,
        skipped_failed,
    } = pending(out, folders, retry_failed);
    queue.reverse(); // pop from the end = expanded order
    let total = queue.len();
    let mut bar = Progress::new(total as u64, "runs", quiet);
    let mut running: Vec<Running> = Vec::new();
    let (mut done, mut failed): (usize, Vec<(String, String)>) = (0, Vec::new());
    // Runs another process held: not run here, not failed.
    let mut held: Vec<String> = Vec::new();
    let start = Instant::now();
    loop {
        while running.len() < jobs {
            let Some(f) = queue.pop() else { break };
            let dir = out.join(&f);
            let log = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(dir.join("log.txt"))
                .with_context(|| format!("{}: cannot open log.txt", dir.display()))
                .map_err(Failure::Other)?;
            let log2 = log.try_clone().map_err(Failure::other)?;
            let child = Proc::new(&exe)
                .arg(worker)
                .arg("--run-one")
                .arg(&dir)
                .arg("--quiet")
                .stdin(Stdio::null())
                .stdout(Stdio::from(log))
                .stderr(Stdio::from(log2))
                .spawn()
                .with_context(|| format!("cannot start {}", exe.display()))
                .map_err(Failure::Other)?;
            running.push(Running { folder: f, child });
        }
        if running.is_empty() {
            break;
        }
        let mut k = 0;
        while k < running.len() {
            match running[k].child.try_wait() {
                Ok(None) => k += 1,
                res => {
                    let r = running.swap_remove(k);
                    let dir = out.join(&r.folder);
                    let status = run_result(&dir).status;
                    let exit = res.ok().flatten();
                    match (exit.map(|e| e.success()), status) {
                        _ if exit.and_then(|e| e.code()) == Some(i32::from(HELD_EXIT)) => {
                            held.push(r.folder)
                        }
                        (Some(true), RunStatus::Finished) => done += 1,
                        (_, st) => {
                            let reason = match (exit.and_then(|e| e.code()), st) {
                                (_, RunStatus::Failed(s)) => s,
                                (Some(c), _) => format!(
                                    "exit code {c}: {}",
                                    reason_from_log(&dir.join("log.txt"))
                                        .unwrap_or_else(|| "see log.txt".into())
                                ),
                                (None, _) => "killed by a signal (see log.txt)".to_string(),
                            };
                            let _ = record_failure(&dir, &reason);
                            failed.push((r.folder, reason));
                        }
                    }
                }
            }
        }
        bar.update(
            (done + failed.len()) as u64,
            total as u64,
            &format!(
                "{done} done, {} running, {} failed, {} held elsewhere",
                running.len(),
                failed.len(),
                held.len()
            ),
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let secs = start.elapsed().as_secs_f64();
    if !held.is_empty() {
        eprintln!(
            "{} runs skipped: another process holds them (it runs them): {}",
            held.len(),
            held.join(", ")
        );
    }
    bar.finish(&format!(
        "{done} finished, {} failed, {} held by another process, in {secs:.1} s ({before} finished before{})",
        failed.len(),
        held.len(),
        if skipped_failed > 0 {
            format!(", {skipped_failed} failed before and skipped: --retry-failed runs them again")
        } else {
            String::new()
        }
    ));
    if let Some((f, reason)) = failed.first() {
        return Err(Failure::other(anyhow!(
            "{} of {} runs failed (each has its reason in FOLDER/{FAILED}); first: {}: {reason}",
            failed.len(),
            total,
            out.join(f).display()
        )));
    }
    Ok(())
}

/// The exit code of a sweep worker whose folder another process holds (an
/// internal code between the sweep and its workers).
const HELD_EXIT: u8 = 3;

/// The worker: the library's [`spheroid::study::run_one`], its log on
/// standard error (the run's `log.txt`); a folder another process holds
/// exits with [`HELD_EXIT`], untouched but for one line of its log.
pub(super) fn run_one(folder: &Path) -> Result<(), Failure> {
    use std::io::Write;
    let mut log = LinesAtOnce::new(std::io::stderr());
    let worked =
        spheroid::study::run_one(folder, &mut log, |_| std::ops::ControlFlow::Continue(()))
            .map_err(Failure::of);
    let _ = log.flush();
    match worked? {
        Worked::Held(e) => {
            let _ = writeln!(log, "skipped: {e}");
            let _ = log.flush();
            std::process::exit(i32::from(HELD_EXIT));
        }
        Worked::Finished { .. } | Worked::Stopped => Ok(()),
    }
}

/// A writer that passes whole lines on, each batch of complete lines in one
/// write. Two workers of two sweeps can append to one `log.txt` at once (the
/// one that holds the folder and the one that finds it held); a formatted
/// line written in pieces, as unbuffered standard error does (and
/// `std::io::LineWriter` for a line's last piece), could be split by the
/// other's pieces.
struct LinesAtOnce<W: std::io::Write> {
    inner: W,
    pending: Vec<u8>,
}

impl<W: std::io::Write> LinesAtOnce<W> {
    fn new(inner: W) -> Self {
        LinesAtOnce {
            inner,
            pending: Vec::new(),
        }
    }
}

impl<W: std::io::Write> std::io::Write for LinesAtOnce<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.pending.extend_from_slice(buf);
        if let Some(end) = self.pending.iter().rposition(|&b| b == b'\n') {
            self.inner.write_all(&self.pending[..=end])?;
            self.pending.drain(..=end);
        }
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.write_all(&self.pending)?;
        self.pending.clear();
        self.inner.flush()
    }
}

fn submit(a: &SweepArgs, file: &Path, out: &Path, n_runs: usize) -> Result<(), Failure> {
    if a.cpus_per_task == 0 {
        return Err(Failure::input(anyhow!(
            "--cpus-per-task: must be at least 1"
        )));
    }
    let tasks = match a.tasks {
        Some(0) => return Err(Failure::input(anyhow!("--tasks: must be at least 1"))),
        Some(t) => t.min(n_runs.max(1)),
        None => n_runs.div_ceil(8).max(1),
    };
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let exe = exe()?;
    let opts = SlurmOptions {
        exe: abs(&exe).display().to_string(),
        sweep_file: abs(file).display().to_string(),
        out: abs(out).display().to_string(),
        tasks,
        cpus_per_task: a.cpus_per_task,
        partition: a.partition.clone(),
        time: a.time.clone(),
        mem: a.mem.clone(),
        retry_failed: a.retry_failed,
    };
    let script = out.join("slurm").join("sweep.sbatch");
    write(&script, sbatch_script(&opts).as_bytes())?;
    if a.no_submit {
        if !a.quiet {
            eprintln!(
                "{}: {tasks} array tasks for {n_runs} runs (not submitted)",
                script.display()
            );
        }
        return Ok(());
    }
    let res = Proc::new("sbatch")
        .arg("--parsable")
        .arg(&script)
        .output()
        .map_err(|e| {
            Failure::other(anyhow!(
                "cannot run sbatch: {e} (the script is {}; submit it by hand or use --no-submit)",
                script.display()
            ))
        })?;
    if !res.status.success() {
        return Err(Failure::other(anyhow!(
            "sbatch {} failed: {}",
            script.display(),
            String::from_utf8_lossy(&res.stderr)
                .trim()
                .replace('\n', " ")
        )));
    }
    let text = String::from_utf8_lossy(&res.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() {
        return Err(Failure::other(anyhow!("sbatch printed no job id")));
    }
    let ids = out.join("slurm").join("job_ids.txt");
    let mut all = std::fs::read_to_string(&ids).unwrap_or_default();
    all.push_str(&format!("{id}\n"));
    write(&ids, all.as_bytes())?;
    if !a.quiet {
        eprintln!(
            "submitted job array {id}: {tasks} tasks for {n_runs} runs; when done: spheroid collect {}",
            out.display()
        );
    }
    println!("{id}");
    Ok(())
}

pub fn collect(a: CollectArgs) -> Result<(), Failure> {
    use spheroid::study::CollectError;
    let c = spheroid::study::collect(&a.dir).map_err(|e| match e {
        CollectError::Write { .. } => Failure::other(e),
        _ => Failure::input(e),
    })?;
    if !a.quiet {
        eprintln!(
            "{}: {} points; {} runs finished, {} failed, {} pending; wrote {} files ({} and plots/)",
            a.dir.display(),
            c.points.len(),
            c.finished,
            c.failed,
            c.pending,
            c.files.len(),
            a.dir.join("collected.csv").display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::LinesAtOnce;
    use std::io::Write;

    /// Records each write the inner writer receives.
    #[derive(Default)]
    struct Writes(Vec<Vec<u8>>);

    impl Write for Writes {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.push(buf.to_vec());
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_line_written_in_pieces_reaches_the_log_in_one_write() {
        let mut w = LinesAtOnce::new(Writes::default());
        let folder = "out/lambda=1/rep02";
        writeln!(w, "running {folder} (pid {})", 14811).unwrap();
        write!(w, "step {}", 3).unwrap();
        assert_eq!(
            w.inner.0,
            vec![b"running out/lambda=1/rep02 (pid 14811)\n".to_vec()]
        );
        writeln!(w, " of {}", 5).unwrap();
        assert_eq!(w.inner.0.last().unwrap(), b"step 3 of 5\n");
        write!(w, "partial").unwrap();
        w.flush().unwrap();
        assert_eq!(w.inner.0.len(), 3);
        assert_eq!(w.inner.0.last().unwrap(), b"partial");
    }
}
