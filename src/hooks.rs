//! Test hooks: the environment variables through which the test suite drives
//! the program into its failure paths. They are not part of the interface
//! (docs/commands.md does not list them); this module is the one place they are
//! named and read.
//!
//! | variable | read by | effect |
//! | --- | --- | --- |
//! | `SPHEROID_INJECT_FAULT=KIND@STEP` | `spheroid run`, `resume` | damages the state at the start of step `STEP` (0-based) the way `KIND` says ([`crate::sim::Fault`]: `nonfinite`, `inverted`, `vanishing`, `exploding`, `factorization`, `factorization-once`) |
//! | `SPHEROID_MEMORY_LIMIT=BYTES` | `spheroid bench-solver`, and the semi-implicit memory check of `run` and `compare` | the available memory, instead of the machine's |

use crate::sim::Fault;

/// Name of the fault-injection hook.
pub const INJECT_FAULT: &str = "SPHEROID_INJECT_FAULT";
/// Name of the memory-limit hook.
pub const MEMORY_LIMIT: &str = "SPHEROID_MEMORY_LIMIT";

/// The fault that [`INJECT_FAULT`] asks for, and its step: `Ok(None)` when the
/// variable is not set, an error message (naming the variable) when it is
/// malformed.
pub fn injected_fault() -> Result<Option<(Fault, u64)>, String> {
    let Ok(spec) = std::env::var(INJECT_FAULT) else {
        return Ok(None);
    };
    let bad = |msg: String| format!("{INJECT_FAULT}: '{spec}': {msg}");
    let (kind, step) = spec
        .split_once('@')
        .ok_or_else(|| bad("expected KIND@STEP".into()))?;
    let kind: Fault = kind.parse().map_err(bad)?;
    let step: u64 = step.parse().map_err(|e| bad(format!("{e}")))?;
    Ok(Some((kind, step)))
}

/// The available memory that [`MEMORY_LIMIT`] sets, in bytes (`None` when it
/// is not set or not a number).
pub fn memory_limit() -> Option<u64> {
    std::env::var(MEMORY_LIMIT).ok()?.trim().parse().ok()
}
