//! What a configuration means to the library: the parameter structs of the
//! energy, the biology and the rewrites, and the time-stepping scheme.

use super::{Config, ImplicitSolver, IntegratorConfig, IntegratorKind};
use crate::biology::proliferation::ProliferationParams;
use crate::energy::EnergyParams;

impl Config {
    /// The energy's parameters (`[mechanics]`, and λ for the face classes).
    pub fn energy_params(&self) -> EnergyParams {
        let m = &self.mechanics;
        EnergyParams {
            kappa_v: m.kappa_v,
            gamma_surface: m.gamma_surface,
            gamma_lni: m.gamma_lni,
            gamma_bulk: m.gamma_bulk,
        }
    }

    /// The active-tension parameters (`[activity]`).
    pub fn activity_params(&self) -> crate::biology::ActivityParams {
        let a = &self.activity;
        crate::biology::ActivityParams {
            sigma: a.sigma,
            tau_m: a.tau_m,
            gamma0: a.gamma0,
        }
    }

    /// The time-stepping scheme (`integrator.kind`, `integrator.solver` and
    /// the solver's keys).
    pub fn scheme(&self) -> crate::integrate::Scheme {
        match self.integrator.kind {
            IntegratorKind::Explicit => crate::integrate::Scheme::Explicit,
            IntegratorKind::Implicit => self.implicit_scheme(),
        }
    }

    /// The semi-implicit scheme `integrator.solver` selects, whatever
    /// `integrator.kind` says.
    pub fn implicit_scheme(&self) -> crate::integrate::Scheme {
        self.integrator.implicit_scheme(self.rearrangement.l_th)
    }

    /// The rearrangement thresholds (`[rearrangement]`).
    pub fn rearrangement_params(&self) -> crate::rewrite::RearrangementParams {
        let r = &self.rearrangement;
        crate::rewrite::RearrangementParams {
            l_th: r.l_th,
            l_new: r.l_new,
            min_age: r.min_age,
        }
    }

    /// The proliferation parameters (`[proliferation]`).
    pub fn proliferation_params(&self) -> ProliferationParams {
        let p = &self.proliferation;
        ProliferationParams {
            lambda: p.lambda,
            k0: p.k0,
            growth_rate: p.growth_rate,
            profile: p.profile,
            division_volume: p.division_volume,
        }
    }
}

impl IntegratorConfig {
    /// The semi-implicit scheme `solver` selects (whatever `kind` says): the
    /// error-controlled step for `"woodbury"` and `"woodbury_cg"` (its
    /// rearrangement threshold `l_th` from the rearrangement keys), the
    /// event-limited one with its linear solver for the others.
    pub fn implicit_scheme(&self, l_th: f64) -> crate::integrate::Scheme {
        use crate::integrate::{LinearSolver as L, Scheme};
        Scheme::EventLimited(match self.solver {
            ImplicitSolver::Direct => L::Direct,
            ImplicitSolver::FrozenPcg => L::FrozenPcg {
                refactor_every: self.refactor_every,
                tol: self.cg_tol,
                max_iter: 30,
            },
            ImplicitSolver::BlockJacobi => L::BlockJacobiPcg {
                tol: self.cg_tol,
                max_iter: 5000,
            },
            ImplicitSolver::Lagged => L::Lagged {
                refactor_every: self.refactor_every,
            },
            ImplicitSolver::Woodbury | ImplicitSolver::WoodburyCg => {
                return Scheme::Controlled(crate::integrate::semi_implicit::Params {
                    error_tol: self.error_tol,
                    dt_min: self.dt_min,
                    dt_max: self.dt_max,
                    cg_tol: self.pcg_tol,
                    l_th,
                    direct: self.solver == ImplicitSolver::Woodbury,
                    norm: self.error_norm,
                    allow_needle_flips: self.allow_needle_flips,
                    ..Default::default()
                })
            }
        })
    }
}
