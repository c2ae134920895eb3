//! Initial conditions: disordered aggregates by Voronoi tessellation.

/// Placeholder until the generator lands (replaced by the init branch).
pub fn generate(n: usize, _seed: u64) -> Result<crate::mesh::Mesh, String> {
    Err(format!("the aggregate generator is not built yet ({n} cells asked)"))
}
