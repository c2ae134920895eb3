//! Preconditioned conjugate gradients: the one implementation, for any SPD
//! operator and preconditioner given as products (the step solves `S` with
//! it, [`super::Direct`]).

/// `Σ a_i b_i`.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Reusable CG vectors.
#[derive(Clone, Debug, Default)]
pub struct Pcg {
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    q: Vec<f64>,
}

/// What a solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PcgResult {
    /// Iterations taken.
    pub iterations: u32,
    /// Whether the residual reached the tolerance.
    pub converged: bool,
    /// `‖b − A x‖ / ‖b‖` at the end (by the recurrence).
    pub relative_residual: f64,
}

impl Pcg {
    /// Solve `A x = b` from `x = 0` until `‖r‖ ≤ tol ‖b‖` or `max_iter`
    /// iterations; `mul_a(v, out)` sets `out = A v`, `precond(r, out)` sets
    /// `out = M⁻¹ r` (`M` SPD). A breakdown (`dᵀAd ≤ 0` or a non-finite
    /// residual: `A` not SPD) ends the solve unconverged.
    pub fn solve(
        &mut self,
        mut mul_a: impl FnMut(&[f64], &mut [f64]),
        mut precond: impl FnMut(&[f64], &mut [f64]),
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
        x.fill(0.0);
        self.r.copy_from_slice(b);
        let b_norm = dot(b, b).sqrt();
        let target = tol * b_norm;
        let mut r_norm = b_norm;
        let mut it = 0;
        if r_norm > target {
            precond(&self.r, &mut self.z);
            self.d.copy_from_slice(&self.z);
            let mut rz = dot(&self.r, &self.z);
            while it < max_iter {
                mul_a(&self.d, &mut self.q);
                let dq = dot(&self.d, &self.q);
                // NaN-aware: a NaN curvature is a breakdown too.
                #[allow(clippy::neg_cmp_op_on_partial_ord)]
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
                if r_norm <= target || !r_norm.is_finite() {
                    break;
                }
                precond(&self.r, &mut self.z);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// On a small SPD system (a 1D Laplacian plus a shift) PCG with the
    /// diagonal preconditioner reaches the tolerance and the exact solution;
    /// an indefinite operator breaks down unconverged.
    #[test]
    fn pcg_solves_an_spd_system_and_stops_on_an_indefinite_one() {
        let n = 40;
        let a = |v: &[f64], out: &mut [f64]| {
            for i in 0..n {
                let l = if i > 0 { v[i - 1] } else { 0.0 };
                let r = if i + 1 < n { v[i + 1] } else { 0.0 };
                out[i] = 2.1 * v[i] - l - r;
            }
        };
        let want: Vec<f64> = (0..n).map(|i| ((i * 7) % 5) as f64 - 2.0).collect();
        let mut b = vec![0.0; n];
        a(&want, &mut b);
        let mut x = vec![1.0; n];
        let mut pcg = Pcg::default();
        let res = pcg.solve(
            a,
            |r, z| z.iter_mut().zip(r).for_each(|(z, r)| *z = r / 2.1),
            &b,
            &mut x,
            1e-12,
            200,
        );
        assert!(res.converged && res.relative_residual <= 1e-12, "{res:?}");
        assert!(res.iterations <= n as u32, "{res:?}");
        let err = x
            .iter()
            .zip(&want)
            .map(|(x, w)| (x - w).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-9, "{err}");
        let neg = |v: &[f64], out: &mut [f64]| out.iter_mut().zip(v).for_each(|(o, v)| *o = -v);
        let res = pcg.solve(neg, |r, z| z.copy_from_slice(r), &b, &mut x, 1e-12, 200);
        assert!(!res.converged && res.iterations == 0, "{res:?}");
    }
}
