//! Integrator "CentralDifference": explicit Newmark with β = 0, γ = ½ (DESIGN §6).
//!
//! u_{n+1} = u_n + Δt v_n + ½Δt² a_n;  a_{n+1} = M⁻¹(f_ext − f_int(u_{n+1}) − cMv_{n+1});
//! v_{n+1} = v_n + ½Δt (a_n + a_{n+1}), with optional mass-proportional damping C = cM.
//! One domain holds the whole model at one level; the levels of the splitter's plan are not
//! used (a plan with several levels is accepted, and `ldpm check` says it is ignored).

use ldpm_engine::checkpoint;
use ldpm_engine::exec::Exec;
use ldpm_engine::explicit;
use ldpm_engine::integrator::{BuildError, IntegratorSpec, Part, Parts, State, StepUse, Stepper};
use ldpm_engine::model::{Domain, Model};
use ldpm_engine::plan::SplitPlan;

ldpm_engine::plugin_params! {
    /// Central difference on the whole model: the parameters.
    #[summary = "explicit central difference (Newmark beta = 0, gamma = 1/2) on the whole model"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct CentralDifference {
        /// time step
        pub dt: f64, unit "s";
        /// mass-proportional damping coefficient c (C = c M)
        pub damping: f64 = 0.0, unit "1/s";
    }
}

impl CentralDifference {
    /// A central-difference integrator with step `dt` [s] and damping `damping` [1/s].
    pub fn new(dt: f64, damping: f64) -> Self {
        CentralDifference { dt, damping }
    }

    /// Physical ranges: Δt > 0 and c ≥ 0, both finite.
    fn check(&self) -> Result<(), String> {
        if !(self.dt > 0.0 && self.dt.is_finite()) {
            return Err(format!("dt must be > 0 s, got {}", self.dt));
        }
        ldpm_engine::validate::value("damping", self.damping, &ldpm_engine::validate::DAMPING)?;
        Ok(())
    }
}

/// The running central-difference integrator: one domain holding the whole model.
pub struct CentralDifferenceStepper {
    domain: Domain,
    state: State,
    damping: f64,
    /// Levels of the splitter's plan (ignored: one domain at Δt).
    plan_levels: usize,
}

impl IntegratorSpec for CentralDifference {
    fn fine_step(&self) -> f64 {
        self.dt
    }
    /// Central difference with step `dt` [s], the same damping.
    fn with_fine_step(&self, dt: f64) -> Option<Box<dyn IntegratorSpec>> {
        Some(Box::new(CentralDifference { dt, ..self.clone() }))
    }
    fn build(
        &self,
        model: &Model,
        plan: &SplitPlan,
        _exec: &Exec,
    ) -> Result<Box<dyn Stepper>, BuildError> {
        let mut domain = Domain::whole(model);
        let mut state = State::zeros(domain.n_dofs(), self.dt);
        explicit::initialize(&mut domain, &mut state, 0.0, self.damping);
        Ok(Box::new(CentralDifferenceStepper {
            domain,
            state,
            damping: self.damping,
            plan_levels: plan.n_levels,
        }))
    }
}

impl Stepper for CentralDifferenceStepper {
    fn macro_step(&self) -> f64 {
        self.state.dt
    }
    fn advance(&mut self, t: f64) {
        explicit::step(&mut self.domain, &mut self.state, t, self.damping);
    }
    fn each_domain_mut(&mut self, f: &mut dyn FnMut(&mut ldpm_engine::model::Domain)) {
        f(&mut self.domain);
    }
    /// The three explicit stages alone.
    fn owner_computes(&self) -> bool {
        true
    }
    fn gather_state(&mut self, what: ldpm_engine::integrator::Gather<'_>) {
        let (only, to_root) = what.of_part(0);
        self.domain.gather_state(&mut self.state, only, to_root);
    }
    fn parts(&self) -> Parts<'_> {
        let mut parts = Parts::new();
        parts.push(Part {
            name: "whole",
            level: 0,
            domain: &self.domain,
            state: &self.state,
        });
        parts
    }
    fn step_uses(&self) -> Vec<StepUse> {
        vec![StepUse {
            part: 0,
            dt: self.state.dt,
        }]
    }
    /// The one part (domain and state): central difference carries nothing else.
    fn save(&self, w: &mut checkpoint::Writer) -> Result<(), checkpoint::CheckpointError> {
        checkpoint::save_part(w, &self.domain, &self.state);
        Ok(())
    }
    fn restore(
        &mut self,
        r: &mut checkpoint::Reader<'_>,
    ) -> Result<(), checkpoint::CheckpointError> {
        checkpoint::restore_part(r, &mut self.domain, &mut self.state)
    }
    fn describe(&self) -> Vec<String> {
        if self.plan_levels > 1 {
            vec![format!(
                "CentralDifference: one domain at dt = {:.4e} s; the splitter's {} levels are not used",
                self.state.dt, self.plan_levels
            )]
        } else {
            Vec::new()
        }
    }
}

ldpm_engine::register_integrator!("CentralDifference", CentralDifference);
