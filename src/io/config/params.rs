//! What a configuration means to the library: the parameter structs of the
//! energy, the biology and the rewrites, and the time-stepping scheme.

use super::{Config, IntegratorConfig, IntegratorKind};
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

    /// The time-stepping scheme (`integrator.kind` and the semi-implicit
    /// step's keys; for `"auto"` the one it picks).
    pub fn scheme(&self) -> crate::integrate::Scheme {
        match self.integrator.kind {
            IntegratorKind::Explicit => crate::integrate::Scheme::Explicit,
            IntegratorKind::Implicit => self.implicit_scheme(),
            IntegratorKind::Auto => self.auto_choice().scheme,
        }
    }

    /// The time step of the run: `integrator.dt`, or the one `"auto"` picks.
    pub fn dt(&self) -> f64 {
        match self.integrator.kind {
            IntegratorKind::Auto => self.auto_choice().dt,
            _ => self.integrator.dt,
        }
    }

    /// The semi-implicit scheme the integrator keys select, whatever
    /// `integrator.kind` says.
    pub fn implicit_scheme(&self) -> crate::integrate::Scheme {
        crate::integrate::Scheme::SemiImplicit(
            self.integrator
                .semi_implicit_params(self.rearrangement.l_th),
        )
    }

    /// What `integrator.kind = "auto"` picked, and why (`None` for the other
    /// kinds): the line a run writes to its log and `summary.json`.
    pub fn integrator_choice(&self) -> Option<crate::integrate::auto::Choice> {
        (self.integrator.kind == IntegratorKind::Auto).then(|| self.auto_choice())
    }

    /// What `integrator.kind = "auto"` picks for this configuration, and why
    /// (whatever `kind` says).
    pub fn auto_choice(&self) -> crate::integrate::auto::Choice {
        crate::integrate::auto::choose(
            self.mechanics.kappa_v,
            self.integrator.dt,
            self.integrator
                .semi_implicit_params(self.rearrangement.l_th),
        )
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
    /// The semi-implicit step's parameters (whatever `kind` says), with the
    /// rearrangement threshold `l_th`.
    pub fn semi_implicit_params(&self, l_th: f64) -> crate::integrate::semi_implicit::Params {
        crate::integrate::semi_implicit::Params {
            error_tol: self.error_tol,
            dt_min: self.dt_min,
            dt_max: self.dt_max,
            l_th,
            s_solver: self.s_solver,
            norm: self.error_norm,
            allow_needle_flips: self.allow_needle_flips,
            ..Default::default()
        }
    }
}
