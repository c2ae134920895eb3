//! The decision-list text format ([`DecisionList`]): growth starts and
//! cleavage-plane vectors given in advance, for the side-by-side runs with
//! the original code (validation/gvm/README.md).
//!
//! One decision per line, fields separated by blanks, `#` starts a comment:
//!
//! * `grow STEP CELL`: the cell starts to grow in step `STEP` (the
//!   simulation's step count when the step begins, [`crate::sim::Counters`]),
//!   if it is then living and not growing;
//! * `plane CELL K WX WY WZ`: a vector `w` for the cell's division attempt
//!   `K` (0 for its first attempt in the run); the lines of one `(CELL, K)`
//!   are its tries, in file order.
//!
//! `CELL` is a cell handle's index (`cell 12` is 12).

use super::InputError;
use crate::biology::proliferation::DecisionList;
use crate::mesh::{CellId, Vec3};
use std::path::Path;

/// Read a decision list.
pub fn read(path: &Path) -> Result<DecisionList, InputError> {
    let text = std::fs::read_to_string(path).map_err(|source| InputError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    parse(&text, path)
}

/// Parse decision-list text; `path` names the source in the list and in errors.
pub fn parse(text: &str, path: &Path) -> Result<DecisionList, InputError> {
    let mut list = DecisionList::new(path.display().to_string());
    let mut grow_lines = std::collections::BTreeMap::new();
    for (i, raw) in text.lines().enumerate() {
        let no = i + 1;
        let bad = |msg: String| InputError::line(path, no, msg);
        let fields: Vec<&str> = raw
            .split('#')
            .next()
            .unwrap_or("")
            .split_whitespace()
            .collect();
        let int = |s: &str, what: &str| {
            s.parse::<u64>()
                .map_err(|_| bad(format!("{what} '{s}' is not a non-negative integer")))
        };
        match fields.as_slice() {
            [] => {}
            ["grow", step, cell] => {
                let (step, cell) = (int(step, "step")?, int(cell, "cell")?);
                if let Some(first) = grow_lines.insert((step, cell), no) {
                    return Err(bad(format!(
                        "repeats the growth start of line {first} (cell {cell}, step {step})"
                    )));
                }
                list.add_start(step, CellId::from_idx(cell as usize));
            }
            ["plane", cell, attempt, w @ ..] if w.len() == 3 => {
                let cell = CellId::from_idx(int(cell, "cell")? as usize);
                let attempt = u32::try_from(int(attempt, "attempt")?)
                    .map_err(|_| bad(format!("attempt '{attempt}' is too large")))?;
                let mut v = [0.0; 3];
                for (x, s) in v.iter_mut().zip(w) {
                    *x = s
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| bad(format!("'{s}' is not a finite number")))?;
                }
                list.add_plane(cell, attempt, Vec3::from(v));
            }
            [word, ..] => {
                return Err(bad(format!(
                    "expected 'grow STEP CELL' or 'plane CELL K WX WY WZ', found '{}'{}",
                    raw.trim(),
                    match *word {
                        "grow" | "plane" => " (wrong number of fields)",
                        _ => "",
                    }
                )))
            }
        }
    }
    Ok(list)
}
