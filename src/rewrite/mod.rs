//! Topological rewrites: cell division, I→H and H→I.
