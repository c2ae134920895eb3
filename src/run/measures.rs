//! What a run records of a state: the shape measures of its time series and
//! summary (docs/model.md §8) and the per-cell data of its snapshots.

use crate::analysis;
use crate::io::vtu;

/// The shape measures of one state; a measure that is undefined is `None`.
pub(super) struct Shape {
    pub volume: f64,
    pub area: f64,
    pub reduced_volume: f64,
    pub reduced_perimeter: Option<f64>,
    pub side_histogram: std::collections::BTreeMap<usize, usize>,
    /// `S` over the six central sections of [`analysis::sections`]: mean, std.
    pub s_mean: Option<f64>,
    pub s_std: Option<f64>,
}

/// An undefined measure as the run's tables and checkpoints record it: NaN
/// (written `NaN` in the CSV tables, `null` in `summary.json`).
pub(super) fn or_nan(x: Option<f64>) -> f64 {
    x.unwrap_or(f64::NAN)
}

/// `V`, `A`, `v`, side numbers, `S` of the central section normal to
/// `normal` (`None` when the section is empty or does not close) and the
/// mean and standard deviation of `S` over [`analysis::sections`].
pub(super) fn measure(m: &crate::mesh::Mesh, normal: crate::mesh::Vec3) -> Shape {
    let volume = analysis::tissue_volume(m);
    let area = analysis::exterior_area(m);
    let s = analysis::central_section(m, normal)
        .ok()
        .and_then(|x| x.reduced_perimeter());
    let (s_mean, s_std) = analysis::sections::s_mean_std(m).unzip();
    Shape {
        volume,
        area,
        reduced_volume: analysis::reduced_volume_of(volume, area),
        reduced_perimeter: s,
        side_histogram: analysis::side_histogram(m),
        s_mean,
        s_std,
    }
}

/// The per-cell data of a snapshot, in the mesh's cell order: `layer` (the
/// depth, 0 for none), `necrotic`, `volume`, `target_volume`, `growing`.
pub fn cell_data(t: &crate::tissue::Tissue, lambda: u32) -> Vec<(&'static str, vtu::CellValues)> {
    use vtu::CellValues::*;
    let m = &t.mesh;
    let cells: Vec<_> = m.cells().collect();
    // The snapshots' `layer` column: the depth, 0 for none.
    let layer: Vec<i64> = cells
        .iter()
        .map(|c| t.layer[c.idx()].depth().map_or(0, i64::from))
        .collect();
    let necrotic: Vec<u8> = cells
        .iter()
        .map(|c| !crate::biology::proliferation::is_living(t.layer[c.idx()], lambda) as u8)
        .collect();
    let by_slot = crate::geometry::cell_volumes(m);
    let volume: Vec<f64> = cells.iter().map(|c| by_slot[c.idx()]).collect();
    let target: Vec<f64> = cells.iter().map(|c| t.target_volume[c.idx()]).collect();
    let growing: Vec<u8> = cells.iter().map(|c| t.growing[c.idx()] as u8).collect();
    vec![
        ("layer", Int64(layer)),
        ("necrotic", UInt8(necrotic)),
        ("volume", Float64(volume)),
        ("target_volume", Float64(target)),
        ("growing", UInt8(growing)),
    ]
}
