//! The range rules of every key (docs/configuration.md), checked on a
//! resolved configuration; an error names the origin that set the key.

use super::{Config, ConfigError, InitialMesh};

impl Config {
    /// Check every range rule (docs/configuration.md). Errors name the origin
    /// `"config"`; [`Config::load`] names the file or `--set` instead.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_with(&|_| None, "config")
    }

    /// `set_by(key)` is the origin that set `key`, if any; `fallback` is named
    /// for keys nobody set.
    pub(super) fn validate_with(
        &self,
        set_by: &dyn Fn(&str) -> Option<String>,
        fallback: &str,
    ) -> Result<(), ConfigError> {
        let origin = |key: &str| set_by(key).unwrap_or_else(|| fallback.to_string());
        let invalid = |key: &str, msg: String| ConfigError::Invalid {
            origin: origin(key),
            key: key.to_string(),
            msg,
        };
        let float = |key: &str, v: f64, rule: Bound| -> Result<(), ConfigError> {
            if !v.is_finite() {
                return Err(invalid(key, format!("must be a finite number, got {v}")));
            }
            let ok = match rule {
                Bound::Any => true,
                Bound::Gt(b) => v > b,
                Bound::Ge(b) => v >= b,
            };
            if ok {
                Ok(())
            } else {
                Err(invalid(key, format!("must be {rule}, got {v}")))
            }
        };
        let int_ge = |key: &str, v: u64, min: u64| -> Result<(), ConfigError> {
            if v >= min {
                Ok(())
            } else {
                Err(invalid(key, format!("must be >= {min}, got {v}")))
            }
        };
        use Bound::{Ge, Gt};

        if let InitialMesh::File(p) = &self.mesh.initial {
            if p.as_os_str().is_empty() {
                return Err(invalid(
                    "mesh.initial",
                    "must be \"generate\" or a mesh path, got an empty string".into(),
                ));
            }
        }
        int_ge("mesh.cells", self.mesh.cells as u64, 1)?;
        float("mesh.relax_max_force", self.mesh.relax_max_force, Gt(0.0))?;

        let m = &self.mechanics;
        float("mechanics.kappa_v", m.kappa_v, Ge(0.0))?;
        float("mechanics.gamma_surface", m.gamma_surface, Ge(0.0))?;
        float("mechanics.gamma_lni", m.gamma_lni, Ge(0.0))?;
        float("mechanics.gamma_bulk", m.gamma_bulk, Ge(0.0))?;

        let p = &self.proliferation;
        int_ge("proliferation.lambda", u64::from(p.lambda), 1)?;
        float("proliferation.k0", p.k0, Ge(0.0))?;
        float("proliferation.growth_rate", p.growth_rate, Ge(0.0))?;
        float("proliferation.division_volume", p.division_volume, Gt(1.0))?;

        let a = &self.activity;
        float("activity.sigma", a.sigma, Ge(0.0))?;
        float("activity.tau_m", a.tau_m, Gt(0.0))?;
        float("activity.gamma0", a.gamma0, Ge(0.0))?;

        let re = &self.rearrangement;
        float("rearrangement.l_th", re.l_th, Gt(0.0))?;
        float("rearrangement.l_new", re.l_new, Gt(0.0))?;
        if re.l_new >= re.l_th {
            // Blame whichever of the two the user set (l_new if both).
            return Err(ConfigError::Invalid {
                origin: set_by("rearrangement.l_new")
                    .or_else(|| set_by("rearrangement.l_th"))
                    .unwrap_or_else(|| fallback.to_string()),
                key: "rearrangement.l_new".to_string(),
                msg: format!(
                    "must be < rearrangement.l_th (= {}), got {}",
                    re.l_th, re.l_new
                ),
            });
        }
        float("rearrangement.min_age", re.min_age, Ge(0.0))?;

        int_ge("division.max_tries", self.division.max_tries as u64, 1)?;

        float("integrator.dt", self.integrator.dt, Gt(0.0))?;
        float("integrator.error_tol", self.integrator.error_tol, Gt(0.0))?;
        float("integrator.dt_min", self.integrator.dt_min, Gt(0.0))?;
        float("integrator.dt_max", self.integrator.dt_max, Gt(0.0))?;
        if self.integrator.dt_max < self.integrator.dt_min {
            return Err(invalid(
                "integrator.dt_max",
                format!(
                    "must be ≥ integrator.dt_min (= {}), got {}",
                    self.integrator.dt_min, self.integrator.dt_max
                ),
            ));
        }

        let run = &self.run;
        int_ge("run.target_cells", run.target_cells as u64, 1)?;
        if let Some(t_max) = run.t_max {
            float("run.t_max", t_max, Gt(0.0))?;
        }
        float("run.output_every", run.output_every, Gt(0.0))?;
        float("run.checkpoint_every", run.checkpoint_every, Gt(0.0))?;
        float("run.validate_every", run.validate_every, Ge(0.0))?;

        let n = self.analysis.section_normal;
        for x in n {
            float("analysis.section_normal", x, Bound::Any)?;
        }
        // Squared norm underflows to 0 only for vectors no plane can be built from.
        if n.iter().map(|x| x * x).sum::<f64>() == 0.0 {
            return Err(invalid(
                "analysis.section_normal",
                format!("must be a nonzero vector, got {n:?}"),
            ));
        }
        Ok(())
    }
}

#[derive(Clone, Copy)]
enum Bound {
    Any,
    Gt(f64),
    Ge(f64),
}

impl std::fmt::Display for Bound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Bound::Any => write!(f, "finite"),
            Bound::Gt(b) => write!(f, "> {b}"),
            Bound::Ge(b) => write!(f, ">= {b}"),
        }
    }
}
