//! The Slurm job-array script of a sweep.
//!
//! Array task `i` of `N` runs shard `i/N` of the sweep (round-robin over the
//! expanded list, see [`super::spec::shard_indices`]) with `--jobs` equal to
//! its CPUs, so each task runs several simulations one after another (task
//! starts cost about half a second each on a small cluster). The shards share
//! nothing but the sweep's output folder, each writing only its own runs'
//! folders, so the tasks need no coordination; a task that is cut off (time
//! limit, pre-emption) is resumed by submitting the sweep again.

use std::path::Path;

/// What goes into the script.
#[derive(Clone, Debug)]
pub struct SlurmOptions {
    /// The `spheroid` executable (an absolute path on a file system the nodes see).
    pub exe: String,
    /// The sweep file (absolute).
    pub sweep_file: String,
    /// The sweep's output folder (absolute).
    pub out: String,
    /// Array tasks (shards).
    pub tasks: usize,
    /// CPUs of each task (`--cpus-per-task`), and its default `--jobs`.
    pub cpus_per_task: usize,
    /// `--partition`, if given.
    pub partition: Option<String>,
    /// `--time` limit of each task, in Slurm's format, if given.
    pub time: Option<String>,
    /// `--mem` of each task, in Slurm's format, if given.
    pub mem: Option<String>,
    /// Re-run failed runs too.
    pub retry_failed: bool,
}

/// Quote for a POSIX shell.
pub fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// The sbatch script.
pub fn sbatch_script(o: &SlurmOptions) -> String {
    let logs = Path::new(&o.out).join("slurm").join("task-%A_%a.out");
    let mut s = String::from("#!/bin/bash\n");
    s.push_str("#SBATCH --job-name=spheroid-sweep\n");
    s.push_str(&format!(
        "#SBATCH --array=0-{}\n",
        o.tasks.saturating_sub(1)
    ));
    s.push_str("#SBATCH --ntasks=1\n");
    s.push_str(&format!("#SBATCH --cpus-per-task={}\n", o.cpus_per_task));
    s.push_str(&format!("#SBATCH --output={}\n", logs.display()));
    if let Some(p) = &o.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(t) = &o.time {
        s.push_str(&format!("#SBATCH --time={t}\n"));
    }
    if let Some(m) = &o.mem {
        s.push_str(&format!("#SBATCH --mem={m}\n"));
    }
    s.push_str("# One array task = one shard of the sweep; several runs per task.\n");
    s.push_str("set -euo pipefail\n");
    s.push_str(&format!(
        "exec {} sweep {} --out {} --shard \"${{SLURM_ARRAY_TASK_ID}}/{}\" --jobs \"${{SLURM_CPUS_PER_TASK:-{}}}\" --quiet{}\n",
        sh_quote(&o.exe),
        sh_quote(&o.sweep_file),
        sh_quote(&o.out),
        o.tasks,
        o.cpus_per_task,
        if o.retry_failed { " --retry-failed" } else { "" }
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn script_has_array_options_and_shard() {
        let s = sbatch_script(&SlurmOptions {
            exe: "/bin/spheroid".into(),
            sweep_file: "/a/it's.toml".into(),
            out: "/out".into(),
            tasks: 4,
            cpus_per_task: 2,
            partition: Some("short".into()),
            time: Some("01:00:00".into()),
            mem: None,
            retry_failed: false,
        });
        assert!(s.contains("#SBATCH --array=0-3\n"));
        assert!(s.contains("#SBATCH --partition=short\n"));
        assert!(s.contains("#SBATCH --time=01:00:00\n"));
        assert!(!s.contains("--mem"));
        assert!(s.contains("--shard \"${SLURM_ARRAY_TASK_ID}/4\""));
        assert!(s.contains("'/a/it'\\''s.toml'"));
    }
}
