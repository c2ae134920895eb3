//! faer's sparse Cholesky of the step's cell-graph system `S`, with its
//! symbolic analysis kept across steps.
//!
//! `S`'s pattern changes with the topology (two cells are coupled where they
//! share a vertex, or touch one cluster of `D`) and with the partition of
//! `D` (at most steps of a growing tissue some edge crosses `merge · ℓ_th`).
//! A symbolic analysis (AMD ordering, elimination tree, supernodes) per
//! change would be redone at nearly every step. So the analysis is made for
//! a larger pattern `P` that survives rearrangements: the **two-ring** of
//! the cell graph (cells `a`, `b` with a cell `c` that shares a vertex with
//! both), with the couplings through clusters of that moment. An I → H
//! transition makes the two cells at the ends of the collapsing edge touch
//! (they had a common neighbour: each shared a vertex with the edge's cells),
//! an H → I makes no new pair, and a cluster of two vertices couples cells
//! that share a vertex with the cells of its edge: all inside `P`. The values
//! of `S` are scattered into `P` (zeros elsewhere) and factorized
//! numerically at every trial. `P` and its analysis are made again only when
//! an entry of `S` falls outside `P`, or the cells change (a division).

use crate::mesh::CellId;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

const NONE: u32 = u32::MAX;

/// `S`'s entries as [`super::Direct`] stores them: row by row, both
/// triangles (`col[ptr[a]..ptr[a + 1]]`, values in the same places), then
/// the extra entries `(extra_row[i], extra_col[i])` (both triangles), whose
/// values follow the rows'.
#[derive(Clone, Copy, Debug)]
pub struct SEntries<'a> {
    /// Row starts into `col`.
    pub ptr: &'a [u32],
    /// Column of each row entry.
    pub col: &'a [u32],
    /// Rows of the extra entries.
    pub extra_row: &'a [u32],
    /// Columns of the extra entries.
    pub extra_col: &'a [u32],
}

impl SEntries<'_> {
    fn n(&self) -> usize {
        self.ptr.len().saturating_sub(1)
    }

    /// Every entry `(row, col)` in value order.
    fn each(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        (0..self.n())
            .flat_map(move |a| {
                self.col[self.ptr[a] as usize..self.ptr[a + 1] as usize]
                    .iter()
                    .map(move |&b| (a as u32, b))
            })
            .chain(
                self.extra_row
                    .iter()
                    .copied()
                    .zip(self.extra_col.iter().copied()),
            )
    }
}

/// The kept pattern, its analysis and the numeric factor.
#[derive(Default)]
pub struct SCholesky {
    /// The cells (the layout's, in its order) the pattern is for.
    cells: Vec<CellId>,
    /// `P`, lower triangle, CSC (sorted rows, the diagonal first).
    col_ptr: Vec<usize>,
    row: Vec<usize>,
    symbolic: Option<SymbolicCholesky<usize>>,
    l_values: Vec<f64>,
    mem: Option<MemBuffer>,
    /// Per value of `S`: the value of `P` it adds to (`NONE` for the upper
    /// triangle).
    to_p: Vec<u32>,
    p_values: Vec<f64>,
    /// Symbolic analyses done.
    pub analyses: u64,
    /// Numeric factorizations done.
    pub factorizations: u64,
}

impl std::fmt::Debug for SCholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SCholesky")
            .field("nnz_p", &self.row.len())
            .field("nnz_l", &self.nnz_l())
            .field("analyses", &self.analyses)
            .finish_non_exhaustive()
    }
}

impl SCholesky {
    /// Stored nonzeros of the kept pattern `P` (lower triangle).
    pub fn nnz_p(&self) -> usize {
        self.row.len()
    }

    /// Stored values of the Cholesky factor `L` (0 before the first analysis).
    pub fn nnz_l(&self) -> usize {
        self.symbolic.as_ref().map_or(0, |s| s.len_val())
    }

    /// Take the pattern of `S` (`s`, its rows the cells `cells`): map its
    /// entries into `P`, and make `P` and its analysis again when an entry
    /// falls outside it or the cells changed. Returns the seconds of the
    /// symbolic analysis (0 when the kept one serves).
    pub fn take_pattern(&mut self, s: SEntries, cells: &[CellId]) -> Result<f64, String> {
        if self.symbolic.is_some() && self.cells == cells && self.map(s) {
            return Ok(0.0);
        }
        let t0 = super::now();
        self.symbolic = None;
        self.build(s)?;
        self.cells.clear();
        self.cells.extend_from_slice(cells);
        let inside = self.map(s);
        debug_assert!(inside, "S outside its own two-ring");
        Ok(super::now() - t0)
    }

    /// The place of `(r, c)` (`r ≥ c`) among `P`'s values.
    fn find(&self, r: u32, c: u32) -> Option<u32> {
        let (s, e) = (self.col_ptr[c as usize], self.col_ptr[c as usize + 1]);
        self.row[s..e]
            .binary_search(&(r as usize))
            .ok()
            .map(|k| (s + k) as u32)
    }

    /// `to_p` for `s`; false when an entry is not in `P`.
    fn map(&mut self, s: SEntries) -> bool {
        if self.col_ptr.len() != s.n() + 1 {
            return false;
        }
        let mut to_p = std::mem::take(&mut self.to_p);
        to_p.clear();
        let mut inside = true;
        for (r, c) in s.each() {
            if r < c {
                to_p.push(NONE);
                continue;
            }
            match self.find(r, c) {
                Some(k) => to_p.push(k),
                None => {
                    inside = false;
                    break;
                }
            }
        }
        self.to_p = to_p;
        inside
    }

    /// `P` from `s` (its two-ring and its extra entries) and its symbolic
    /// analysis.
    fn build(&mut self, s: SEntries) -> Result<(), String> {
        let n = s.n();
        let ring = |a: usize| &s.col[s.ptr[a] as usize..s.ptr[a + 1] as usize];
        // Per column c the rows r ≥ c of the two-ring, and the extras.
        let mut extra: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (r, c) in s.extra_row.iter().zip(s.extra_col) {
            if r >= c {
                extra[*c as usize].push(*r);
            }
        }
        let mut mark = vec![NONE; n];
        let mut rows: Vec<u32> = Vec::new();
        self.col_ptr.clear();
        self.col_ptr.push(0);
        self.row.clear();
        for c in 0..n {
            rows.clear();
            for &b in ring(c) {
                for &r in ring(b as usize) {
                    if r as usize >= c && mark[r as usize] != c as u32 {
                        mark[r as usize] = c as u32;
                        rows.push(r);
                    }
                }
            }
            for &r in &extra[c] {
                if mark[r as usize] != c as u32 {
                    mark[r as usize] = c as u32;
                    rows.push(r);
                }
            }
            rows.sort_unstable();
            self.row.extend(rows.iter().map(|&r| r as usize));
            self.col_ptr.push(self.row.len());
        }
        let par = Par::Seq;
        let pat = SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row);
        let sym = factorize_symbolic_cholesky(
            pat,
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| format!("symbolic analysis of S: {e:?}"))?;
        self.l_values.clear();
        self.l_values.resize(sym.len_val(), 0.0);
        let req = StackReq::any_of(&[
            sym.factorize_numeric_llt_scratch::<f64>(par, Default::default()),
            sym.solve_in_place_scratch::<f64>(1, par),
        ]);
        self.mem = Some(MemBuffer::new(req));
        self.symbolic = Some(sym);
        self.analyses += 1;
        Ok(())
    }

    /// The numeric factorization of `S` with the values `s_values` (in the
    /// order of the [`SEntries`] last taken).
    pub fn factor(&mut self, s_values: &[f64]) -> Result<(), String> {
        let (Some(sym), Some(mem)) = (self.symbolic.as_ref(), self.mem.as_mut()) else {
            return Err("no symbolic analysis of S".into());
        };
        self.p_values.clear();
        self.p_values.resize(self.row.len(), 0.0);
        for (&k, &v) in self.to_p.iter().zip(s_values) {
            if k != NONE {
                self.p_values[k as usize] += v;
            }
        }
        let n = self.col_ptr.len() - 1;
        let pat = SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row);
        sym.factorize_numeric_llt(
            &mut self.l_values,
            SparseColMatRef::new(pat, &self.p_values),
            Side::Lower,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(mem),
            Default::default(),
        )
        .map_err(|e| format!("Cholesky of S: {e:?}"))?;
        self.factorizations += 1;
        // faer can report success with a non-finite factor (see its
        // regularization); S is SPD by construction, so this is a failure.
        if self.l_values.iter().any(|x| !x.is_finite()) {
            return Err("non-finite Cholesky factor of S".into());
        }
        Ok(())
    }

    /// `w ← S⁻¹ w` with the last factor.
    pub fn solve(&mut self, w: &mut [f64]) {
        if let (Some(sym), Some(mem)) = (self.symbolic.as_ref(), self.mem.as_mut()) {
            let n = w.len();
            LltRef::new(sym, &self.l_values).solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(w, n, 1),
                Par::Seq,
                MemStack::new(mem),
            );
        }
    }
}
