//! The memory a run will need, estimated from its configuration before it
//! starts, and the check that refuses a run that would not fit.

use super::{Config, ConfigError, InitialMesh};

/// Peak resident memory of a run per cell of its largest tissue (explicit
/// integrator, outputs and checkpoints included). Measured with
/// `/usr/bin/time -v` (maximum resident set size): 232 MB at 10,021 cells and
/// 688 MB at 30,056 cells (generation, 10–20 steps, one output and checkpoint),
/// i.e. 23 KB per cell; rounded up to 24 KiB.
pub const MEMORY_BYTES_PER_CELL: u64 = 24 * 1024;
/// Memory of a run apart from its tissue (program, buffers).
pub const MEMORY_BASE_BYTES: u64 = 16 << 20;

/// Estimated peak memory (bytes) of an explicit run whose largest tissue has
/// `cells` cells: the one estimate (runs, `init`, `bench-solver`, and the
/// base of the semi-implicit estimate).
pub fn memory_for_cells(cells: usize) -> u64 {
    MEMORY_BASE_BYTES.saturating_add((cells as u64).saturating_mul(MEMORY_BYTES_PER_CELL))
}

/// Estimated peak memory (bytes) of a run with the semi-implicit direct step
/// (`integrator.kind = "implicit"`) whose largest tissue has `cells` cells:
/// the explicit run's and
/// [`crate::integrate::semi_implicit::direct::BYTES_PER_CELL`] per cell.
pub fn memory_for_direct_step(cells: usize) -> u64 {
    memory_for_cells(cells).saturating_add(
        (cells as u64).saturating_mul(crate::integrate::semi_implicit::direct::BYTES_PER_CELL),
    )
}

impl Config {
    /// The largest tissue a run of this configuration is expected to hold, and
    /// the key that sets it: the starting tissue (`start_cells`, or
    /// `mesh.cells` for a generated one), or `run.target_cells` if the run is
    /// meant to grow to it (no time limit, `run.t_max`).
    pub fn peak_cells(&self, start_cells: Option<usize>) -> (usize, &'static str) {
        let start = match (&self.mesh.initial, start_cells) {
            (_, Some(n)) => (n, "mesh.initial"),
            (InitialMesh::Generate, None) => (self.mesh.cells, "mesh.cells"),
            (InitialMesh::File(_), None) => (0, "mesh.initial"),
        };
        if self.run.t_max.is_none() && self.run.target_cells > start.0 {
            (self.run.target_cells, "run.target_cells")
        } else {
            start
        }
    }

    /// Estimated peak memory (bytes) of a run of this configuration.
    pub fn estimated_memory(&self, start_cells: Option<usize>) -> u64 {
        memory_for_cells(self.peak_cells(start_cells).0)
    }

    /// Refuse a run whose estimated memory exceeds `available` bytes (the
    /// machine's, [`crate::sys::available_memory`], when `None`); `origin` names the
    /// configuration's source in the error.
    pub fn check_memory(
        &self,
        start_cells: Option<usize>,
        available: Option<u64>,
        origin: &str,
    ) -> Result<(), ConfigError> {
        let Some(avail) = available.or_else(crate::sys::available_memory) else {
            return Ok(());
        };
        let need = self.estimated_memory(start_cells);
        if need <= avail {
            return Ok(());
        }
        let (n, key) = self.peak_cells(start_cells);
        let gb = |b: u64| b as f64 / 1e9;
        Err(ConfigError::Invalid {
            origin: origin.to_string(),
            key: key.to_string(),
            msg: format!(
                "a tissue of {n} cells needs about {:.1} GB ({} KiB per cell), more than the {:.1} GB this machine has available",
                gb(need),
                MEMORY_BYTES_PER_CELL / 1024,
                gb(avail)
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_estimate_refuses_what_does_not_fit() {
        let mut c = Config::load(None, &[]).unwrap();
        c.mesh.cells = 10_000_000;
        let e = c.check_memory(None, Some(16 << 30), "x.toml").unwrap_err();
        assert_eq!(e.key(), Some("mesh.cells"));
        assert!(e
            .to_string()
            .starts_with("x.toml: key 'mesh.cells': a tissue of 10000000 cells"));
        c.mesh.cells = 10_000;
        assert!(c.check_memory(None, Some(16 << 30), "x.toml").is_ok());
        // Growing to the target is what counts when there is no time limit.
        c.run.target_cells = 5_000_000;
        let e = c.check_memory(None, Some(16 << 30), "x.toml").unwrap_err();
        assert_eq!(e.key(), Some("run.target_cells"));
        c.run.t_max = Some(10.0);
        assert!(c.check_memory(None, Some(16 << 30), "x.toml").is_ok());
    }
}
