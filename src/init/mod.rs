//! Initial conditions: disordered aggregates by Voronoi tessellation.
