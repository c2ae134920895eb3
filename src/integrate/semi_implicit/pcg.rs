//! Preconditioned conjugate gradients on `A x = b` with `A = shift·I + B +
//! 2κ G Gᵀ` (products by the blocks of `B` and two sparse products by `G`;
//! `G Gᵀ` is never formed) and the Woodbury preconditioner.

use super::gauss_newton::{Layout, StepMatrix};
use super::woodbury::Woodbury;

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `y = (shift·I + B + 2κ G Gᵀ) x`; `w` is scratch of length `n_cells`.
pub fn mul_a(lay: &Layout, mat: &StepMatrix, shift: f64, x: &[f64], y: &mut [f64], w: &mut [f64]) {
    mat.mul_b(lay, shift, x, y);
    mat.mul_gt(lay, x, w);
    mat.add_g(lay, w, mat.two_kappa, y);
}

/// Reusable CG vectors.
#[derive(Clone, Debug, Default)]
pub struct Pcg {
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    q: Vec<f64>,
    w: Vec<f64>,
}

/// What a solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PcgResult {
    pub iterations: u32,
    pub converged: bool,
    /// `‖b − A x‖ / ‖b‖` at the end.
    pub relative_residual: f64,
}

impl Pcg {
    /// Solve `A x = b` from the initial guess in `x` until `‖r‖ ≤ tol ‖b‖`
    /// or `max_iter` iterations.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        lay: &Layout,
        mat: &StepMatrix,
        pre: &mut Woodbury,
        shift: f64,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: u32,
    ) -> PcgResult {
        let n = b.len();
        for v in [&mut self.r, &mut self.z, &mut self.d, &mut self.q] {
            v.clear();
            v.resize(n, 0.0);
        }
        self.w.clear();
        self.w.resize(lay.n_cells(), 0.0);
        let b_norm = dot(b, b).sqrt();
        mul_a(lay, mat, shift, x, &mut self.q, &mut self.w);
        for i in 0..n {
            self.r[i] = b[i] - self.q[i];
        }
        let target = tol * b_norm;
        let mut r_norm = dot(&self.r, &self.r).sqrt();
        let mut it = 0;
        if r_norm > target {
            pre.apply(lay, mat, &self.r, &mut self.z);
            self.d.copy_from_slice(&self.z);
            let mut rz = dot(&self.r, &self.z);
            while it < max_iter {
                mul_a(lay, mat, shift, &self.d, &mut self.q, &mut self.w);
                let dq = dot(&self.d, &self.q);
                if !(dq > 0.0) {
                    break;
                }
                let alpha = rz / dq;
                for i in 0..n {
                    x[i] += alpha * self.d[i];
                    self.r[i] -= alpha * self.q[i];
                }
                it += 1;
                r_norm = dot(&self.r, &self.r).sqrt();
                if r_norm <= target {
                    break;
                }
                pre.apply(lay, mat, &self.r, &mut self.z);
                let rz_new = dot(&self.r, &self.z);
                let beta = rz_new / rz;
                rz = rz_new;
                for i in 0..n {
                    self.d[i] = self.z[i] + beta * self.d[i];
                }
            }
        }
        PcgResult {
            iterations: it,
            converged: r_norm <= target,
            relative_residual: if b_norm > 0.0 { r_norm / b_norm } else { 0.0 },
        }
    }
}
