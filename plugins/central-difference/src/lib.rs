//! Integrator "CentralDifference": explicit Newmark with β = 0, γ = ½ (DESIGN §6).
//!
//! u_{n+1} = u_n + Δt v_n + ½Δt² a_n;  a_{n+1} = M⁻¹(f_ext − f_int(u_{n+1}) − cMv_{n+1});
//! v_{n+1} = v_n + ½Δt (a_n + a_{n+1}), with optional mass-proportional damping C = cM.
//! One domain holds the whole model; the splitter's partition is ignored.

use ldpm_engine::explicit;
use ldpm_engine::integrator::{Integrator, Part, Partition, Parts, State, StepUse};
use ldpm_engine::model::{Domain, Model};
use ldpm_engine::registry::{ParamDoc, Plugin};
use serde::Deserialize;

/// Central difference on the whole model.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CentralDifference {
    /// Time step Δt [s].
    pub dt: f64,
    /// Mass-proportional damping coefficient c [1/s] (C = cM); default 0.
    #[serde(default)]
    pub damping: f64,
    #[serde(skip)]
    run: Option<(Domain, State)>,
}

impl CentralDifference {
    /// A central-difference integrator with step `dt` [s] and damping `damping` [1/s].
    pub fn new(dt: f64, damping: f64) -> Self {
        CentralDifference {
            dt,
            damping,
            run: None,
        }
    }
}

impl Plugin for CentralDifference {
    const SUMMARY: &'static str =
        "explicit central difference (Newmark beta = 0, gamma = 1/2) on the whole model";
    const PARAMS: &'static [ParamDoc] = &[
        ParamDoc {
            name: "dt",
            unit: "s",
            default: "required",
            doc: "time step",
        },
        ParamDoc {
            name: "damping",
            unit: "1/s",
            default: "0",
            doc: "mass-proportional damping coefficient c (C = c M)",
        },
    ];
    fn validate(&self) -> Result<(), String> {
        if !(self.dt > 0.0 && self.dt.is_finite()) {
            return Err(format!("dt must be > 0 s, got {}", self.dt));
        }
        if !(self.damping >= 0.0 && self.damping.is_finite()) {
            return Err(format!("damping must be >= 0 1/s, got {}", self.damping));
        }
        Ok(())
    }
}

impl Integrator for CentralDifference {
    fn fine_step(&self) -> f64 {
        self.dt
    }
    fn macro_step(&self) -> f64 {
        self.dt
    }
    fn setup(&mut self, model: &Model, _partition: &Partition) -> Result<(), String> {
        let mut d = Domain::whole(model);
        let mut s = State::zeros(d.n_dofs(), self.dt);
        explicit::initialize(&mut d, &mut s, 0.0, self.damping);
        self.run = Some((d, s));
        Ok(())
    }
    fn advance(&mut self, t: f64) {
        let (d, s) = self.run.as_mut().expect("setup before advance");
        explicit::step(d, s, t, self.damping);
    }
    fn parts(&self) -> Parts<'_> {
        match &self.run {
            Some((d, s)) => Parts::One([Part {
                name: "whole",
                domain: d,
                state: s,
            }]),
            None => Parts::Empty,
        }
    }
    fn step_uses(&self) -> Vec<StepUse> {
        vec![StepUse {
            part: 0,
            dt: self.dt,
        }]
    }
}

ldpm_engine::register_integrator!("CentralDifference", CentralDifference);
