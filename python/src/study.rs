//! Studies from Python: `sweep` runs a sweep file's runs on threads of this
//! process, `collect` aggregates them. The expansion, the folders, the
//! choice of the runs still to do and the one-run worker are the library's
//! (`spheroid::study`), the same the command line's `spheroid sweep` calls,
//! so the folders are those of `spheroid sweep` and either resumes the other.

use crate::{close, drive, guard, os_error, pool, progress_object, Control};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use spheroid::study::{
    collect::run_result, pending, prepare, record_failure, run_one, CollectError, PrepareError,
    RunStatus, Sweep, SweepError, Worked,
};
use std::io::Write;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

fn sweep_error(e: SweepError) -> PyErr {
    match &e {
        SweepError::Io { source, .. } => os_error(source.kind(), e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn prepare_error(e: PrepareError) -> PyErr {
    match &e {
        PrepareError::Io { source, .. } => os_error(source.kind(), e.to_string()),
        _ => PyValueError::new_err(format!("{e}; choose another out")),
    }
}

/// What became of one run.
enum Outcome {
    Finished,
    FinishedBefore,
    Stopped,
    Held,
    Failed(String),
}

/// The library's worker on the run in `dir`, its log appended to the
/// folder's `log.txt` (as the command line's worker processes write it); a
/// failure (or a panic) is recorded in `failed.txt` with its reason.
fn one(dir: &Path, ctl: &Control) -> Outcome {
    let mut log: Box<dyn Write> = match std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join("log.txt"))
    {
        Ok(f) => Box::new(f),
        Err(_) => Box::new(std::io::sink()),
    };
    let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_one(dir, &mut log, |_| {
            if ctl.stopped() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
    }));
    let error = match res {
        Ok(Ok(Worked::Finished { before: false })) => return Outcome::Finished,
        Ok(Ok(Worked::Finished { before: true })) => return Outcome::FinishedBefore,
        Ok(Ok(Worked::Stopped)) => return Outcome::Stopped,
        Ok(Ok(Worked::Held(e))) => {
            let _ = writeln!(log, "skipped: {e}");
            return Outcome::Held;
        }
        Ok(Err(e)) => e.to_string(),
        Err(p) => format!(
            "internal error in spheroid (a bug: please report it): {}",
            crate::panic_message(p.as_ref())
        ),
    };
    let _ = writeln!(log, "error: {error}");
    // A run whose dynamics failed says why in its summary.
    let reason = match run_result(dir).status {
        RunStatus::Failed(s) => s,
        _ => error,
    };
    let _ = record_failure(dir, &reason);
    Outcome::Failed(reason)
}

/// Run the runs of the sweep file `file` into the folder `out`, `jobs` at a
/// time on threads of this process (default: one per core), as `spheroid
/// sweep FILE --out OUT` does with processes: the same folders, files and
/// results; finished runs are skipped, failed ones too unless
/// `retry_failed`, the others resumed. Ctrl-C stops every run after its step
/// under way (`KeyboardInterrupt`): each is left resumable, and calling
/// `sweep` again goes on. Returns what happened: `runs`, `finished` (now),
/// `finished_before`, `failed` (folder → reason), `skipped_failed`, `held`
/// (folders another process runs).
#[pyfunction]
#[pyo3(signature = (file, out, *, jobs=None, retry_failed=false, progress=None))]
pub(crate) fn sweep<'py>(
    py: Python<'py>,
    file: PathBuf,
    out: PathBuf,
    jobs: Option<usize>,
    retry_failed: bool,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let jobs = match jobs {
        Some(0) => return Err(PyValueError::new_err("jobs: must be at least 1")),
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let (n_runs, todo) = py.detach(|| {
        guard(|| {
            let sweep = Sweep::load(&file).map_err(sweep_error)?;
            let runs = sweep.runs();
            let all: Vec<usize> = (0..runs.len()).collect();
            prepare(&sweep, &out, &all).map_err(prepare_error)?;
            let folders: Vec<String> = runs.into_iter().map(|r| r.folder).collect();
            Ok((folders.len(), pending(&out, &folders, retry_failed)))
        })
    })?;
    let progress = progress_object(py, progress, true, "runs")?;
    let queue = &todo.queue;
    let total = queue.len();
    let driver = pool(1)?;
    let (res, interrupt) = drive(py, &driver, progress.as_ref(), |ctl| {
        let next = AtomicUsize::new(0);
        let running = AtomicUsize::new(0);
        let outcomes: Mutex<Vec<(String, Outcome)>> = Mutex::new(Vec::new());
        let report = |outcomes: &[(String, Outcome)]| {
            let count = |f: fn(&Outcome) -> bool| outcomes.iter().filter(|(_, o)| f(o)).count();
            let failed = count(|o| matches!(o, Outcome::Failed(_)));
            let held = count(|o| matches!(o, Outcome::Held));
            let done = count(|o| matches!(o, Outcome::Finished | Outcome::FinishedBefore));
            ctl.report(
                (done + failed) as u64,
                total as u64,
                format!(
                    "{done} done, {} running, {failed} failed, {held} held elsewhere",
                    running.load(Ordering::Relaxed)
                ),
            );
        };
        report(&[]);
        std::thread::scope(|s| {
            for _ in 0..jobs.min(total) {
                s.spawn(|| loop {
                    if ctl.stopped() {
                        break;
                    }
                    let Some(f) = queue.get(next.fetch_add(1, Ordering::Relaxed)) else {
                        break;
                    };
                    running.fetch_add(1, Ordering::Relaxed);
                    let o = one(&out.join(f), ctl);
                    running.fetch_sub(1, Ordering::Relaxed);
                    let mut all = outcomes.lock().unwrap_or_else(|e| e.into_inner());
                    all.push((f.clone(), o));
                    report(&all);
                });
            }
        });
        Ok(outcomes.into_inner().unwrap_or_else(|e| e.into_inner()))
    });
    let outcomes = res?;
    let d = PyDict::new(py);
    let failed = PyDict::new(py);
    let held = PyList::empty(py);
    let (mut finished, mut before) = (0usize, todo.finished);
    for (f, o) in &outcomes {
        match o {
            Outcome::Finished => finished += 1,
            Outcome::FinishedBefore => before += 1,
            Outcome::Failed(why) => failed.set_item(f, why)?,
            Outcome::Held => held.append(f)?,
            Outcome::Stopped => {}
        }
    }
    let msg = format!(
        "{finished} finished, {} failed, {} held by another process ({before} finished before{})",
        failed.len(),
        held.len(),
        if todo.skipped_failed > 0 {
            format!(
                ", {} failed before and skipped: retry_failed=True runs them again",
                todo.skipped_failed
            )
        } else {
            String::new()
        }
    );
    close(
        py,
        progress.as_ref(),
        if interrupt.is_some() { "stopped" } else { &msg },
    );
    if let Some(e) = interrupt {
        return Err(e);
    }
    d.set_item("runs", n_runs)?;
    d.set_item("finished", finished)?;
    d.set_item("finished_before", before)?;
    d.set_item("failed", failed)?;
    d.set_item("skipped_failed", todo.skipped_failed)?;
    d.set_item("held", held)?;
    Ok(d)
}

/// Aggregate a sweep's finished runs (`spheroid collect DIR`): writes
/// `DIR/collected.csv`, `runs.csv`, `sides.csv` and `plots/`, and returns
/// what it found.
#[pyfunction]
pub(crate) fn collect<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let c = py.detach(|| {
        guard(|| {
            spheroid::study::collect(&dir).map_err(|e| match &e {
                CollectError::Write { source, .. } => os_error(source.kind(), e.to_string()),
                _ => PyValueError::new_err(e.to_string()),
            })
        })
    })?;
    let d = PyDict::new(py);
    d.set_item("finished", c.finished)?;
    d.set_item("failed", c.failed)?;
    d.set_item("pending", c.pending)?;
    let files: Vec<String> = c.files.iter().map(|f| f.display().to_string()).collect();
    d.set_item("files", files)?;
    let points = PyList::empty(py);
    for p in &c.points {
        let pd = PyDict::new(py);
        pd.set_item("name", &p.name)?;
        pd.set_item("runs", p.runs)?;
        pd.set_item("finished", p.finished)?;
        pd.set_item("failed", p.failed)?;
        let stats = PyDict::new(py);
        for (k, (m, s)) in &p.stats {
            stats.set_item(k, (m, s))?;
        }
        pd.set_item("stats", stats)?;
        let sides = PyDict::new(py);
        for (k, (m, s)) in &p.sides {
            sides.set_item(k, (m, s))?;
        }
        pd.set_item("sides", sides)?;
        points.append(pd)?;
    }
    d.set_item("points", points)?;
    Ok(d)
}
