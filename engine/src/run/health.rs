//! The run's health: the energy ledger summed over the parts, the energy balance error, and
//! the checks that stop a run (NaN, energy created, energy growing without bound).
//!
//! Energy balance (DESIGN §7), summed over the stepper's parts:
//! E_kin* + W_int + W_damp − W_ext − W_iface − E_kin*(0) = 0, with E_kin* = ½vᵀMv − (Δt²/8)aᵀMa
//! the shadow kinetic energy that central difference conserves exactly on linear systems. The
//! energy error is this imbalance over the largest of E_kin, W_int, |W_ext| seen so far.
//!
//! A run stops as energy growth when this error exceeds `health.energy_growth_tol` (energy
//! created). The shadow energy is conserved even by an unstable linear run (it becomes
//! indefinite), so instability is also watched on the mechanical energy
//! E_mech = ½v_{n+½}ᵀMv_{n+½} + W_int + W_damp: a stable run keeps it within a factor of about
//! 1/(1 − (Δt/Δt_crit)²) of the energy put in (E_kin*(0) + W_ext + W_iface); an unstable one
//! grows it exponentially past `health.max_energy_ratio`.
//!
//! Interface work can hide a divergence from both checks: a multi-time-step run whose
//! interface feeds energy in keeps the ledger balanced (the interface work is on both sides)
//! and counts that energy as put in. So each part is also held to an absolute bound that
//! interface work does not raise: its half-step kinetic energy may not exceed
//! `health.max_energy_ratio` times the largest energy put in by the initial state and the
//! loads alone, E_kin*(0) + |W_ext| (a stable run moves energy between parts but never has
//! more than it was given: the interfaces of GC dissipate, those of PH conserve).

use super::summary::Status;
use crate::checkpoint::{CheckpointError, Reader, Writer};
use crate::integrator::Part;
use crate::scenario;

/// Totals of the ledger over the parts [J].
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Totals {
    /// ½vᵀMv.
    pub kinetic: f64,
    /// ½v_{n+½}ᵀMv_{n+½}.
    pub half: f64,
    /// Shadow kinetic energy.
    pub shadow: f64,
    /// Internal work.
    pub w_int: f64,
    /// External work.
    pub w_ext: f64,
    /// Damping work.
    pub w_damp: f64,
    /// Work of the coupling forces between levels.
    pub w_iface: f64,
    /// Shadow kinetic energy at the start.
    pub initial: f64,
    /// The largest half-step kinetic energy of one part.
    pub part_half_max: f64,
    /// Index of that part (in [`crate::integrator::Stepper::parts`] order).
    pub part_half_argmax: usize,
}

impl Totals {
    /// The ledger totals of `parts` now.
    pub fn of(parts: &[Part<'_>]) -> Totals {
        let mut t = Totals::default();
        for (i, p) in parts.iter().enumerate() {
            let s = p.state;
            let k = p.domain.kinetic_energies(s);
            if i == 0 || k.half_step > t.part_half_max || k.half_step.is_nan() {
                t.part_half_max = k.half_step;
                t.part_half_argmax = i;
            }
            t.kinetic += k.plain;
            t.half += k.half_step;
            t.shadow += k.shadow;
            t.w_int += s.ledger.internal_work;
            t.w_ext += s.ledger.external_work;
            t.w_damp += s.ledger.damping_work;
            t.w_iface += s.ledger.interface_work;
            t.initial += s.ledger.initial_kinetic;
        }
        t
    }
}

/// Energy stored in the facets of `parts` [J] (one pass over every facet).
pub(crate) fn stored(parts: &[Part<'_>]) -> f64 {
    parts
        .iter()
        .map(|p| p.domain.stored_energy(&p.state.u))
        .sum()
}

/// The health checks and the running extremes they need.
pub(crate) struct Health {
    /// `health.energy_growth_tol`.
    tol: f64,
    /// `health.max_energy_ratio`.
    ratio_max: f64,
    /// Largest energy scale seen [J].
    scale_max: f64,
    /// Largest energy put in so far [J].
    input_max: f64,
    /// Largest |energy error| so far [-].
    pub err_max: f64,
    /// Largest energy put in by the initial state and the loads alone, E_kin*(0) + |W_ext|
    /// [J] (the bound of the absolute check).
    base_max: f64,
}

impl Health {
    /// The checks of a scene's `health` block.
    pub fn new(h: &scenario::Health) -> Self {
        Health {
            tol: h.energy_growth_tol,
            ratio_max: h.max_energy_ratio,
            scale_max: 0.0,
            input_max: 0.0,
            err_max: 0.0,
            base_max: 0.0,
        }
    }

    /// Write the running extremes to a checkpoint.
    pub fn save(&self, w: &mut Writer) {
        for x in [self.scale_max, self.input_max, self.err_max, self.base_max] {
            w.f64(x);
        }
    }

    /// Read the running extremes written by [`Health::save`].
    pub fn restore(&mut self, r: &mut Reader<'_>) -> Result<(), CheckpointError> {
        self.scale_max = r.f64("the health accumulators")?;
        self.input_max = r.f64("the health accumulators")?;
        self.err_max = r.f64("the health accumulators")?;
        self.base_max = r.f64("the health accumulators")?;
        Ok(())
    }

    /// Check the state after macro step `step` (time `t`) whose totals are `tt`: the energy
    /// balance error, and why the run must stop, if it must.
    pub fn check(
        &mut self,
        step: u64,
        t: f64,
        parts: &[Part<'_>],
        tt: &Totals,
    ) -> (f64, Option<(Status, String)>) {
        let scale = tt
            .kinetic
            .abs()
            .max(tt.w_int.abs())
            .max(tt.w_ext.abs())
            .max(tt.initial.abs());
        self.scale_max = self.scale_max.max(scale);
        let imbalance = tt.shadow + tt.w_int + tt.w_damp - tt.w_ext - tt.w_iface - tt.initial;
        let err = if self.scale_max > 0.0 {
            imbalance / self.scale_max
        } else {
            0.0
        };
        if !err.is_finite() || !tt.kinetic.is_finite() {
            return (err, Some((Status::Nan, nonfinite_message(step, t, parts))));
        }
        self.err_max = self.err_max.max(err.abs());
        self.input_max = self.input_max.max(tt.initial + tt.w_ext + tt.w_iface);
        let mech = tt.half + tt.w_int + tt.w_damp;
        let ratio = if self.input_max > 0.0 {
            mech / self.input_max
        } else {
            0.0
        };
        self.base_max = self.base_max.max(tt.initial + tt.w_ext.abs());
        let part_ratio = tt.part_half_max / self.base_max;
        let why = if ratio > self.ratio_max {
            format!(
                "mechanical energy {mech:.4e} J is {ratio:.3e} times the energy put in ({:.4e} J), above max_energy_ratio = {}",
                self.input_max, self.ratio_max
            )
        } else if err > self.tol && step > 2 {
            format!(
                "the energy balance error {err:.3e} exceeds energy_growth_tol = {} ({imbalance:.4e} J created)",
                self.tol
            )
        } else if self.base_max > 0.0 && !(part_ratio <= self.ratio_max) {
            let p = &parts[tt.part_half_argmax];
            format!(
                "the kinetic energy of part {} (level {}) {:.4e} J is {part_ratio:.3e} times the energy put in by the initial state and the loads ({:.4e} J), above max_energy_ratio = {}; the interface work ({:.4e} J) balances the ledger but the run has diverged",
                p.name, p.level, tt.part_half_max, self.base_max, self.ratio_max, tt.w_iface
            )
        } else {
            return (err, None);
        };
        let (p, speed) = fastest(parts);
        let msg = format!(
            "energy growth at step {step} (t = {t:.6e} s): {why}; fastest particle {p} at {speed:.3e} m/s; the step is likely above the stable step"
        );
        (err, Some((Status::EnergyGrowth, msg)))
    }
}

/// Where the first NaN or infinity is: particle, part and first non-finite traction (on a
/// rank of a distributed run among the tractions it stores, those of its chunks and of its
/// snapshot pieces: the latter hold their last values from this rank or a move, finite, so a
/// facet of another rank's chunk is not named and never a wrong one).
fn nonfinite_message(step: u64, t: f64, parts: &[Part<'_>]) -> String {
    let at = match find_nonfinite(parts) {
        Some((p, name)) => format!("at particle {p} (subdomain {name})"),
        None => "in the energy ledger (every displacement, velocity and acceleration is finite)"
            .to_string(),
    };
    let facet = parts
        .iter()
        .find_map(|q| {
            let d = q.domain;
            d.sigma
                .iter()
                .position(|s| !s.iter().all(|v| v.is_finite()))
                .map(|k| {
                    format!(
                        "; first non-finite traction on facet {} (particles {}-{})",
                        d.facets.model_id[k],
                        d.global[d.facets.i[k] as usize],
                        d.global[d.facets.j[k] as usize]
                    )
                })
        })
        .unwrap_or_default();
    format!(
        "NaN or infinity at step {step} (t = {t:.6e} s) {at}{facet}; outputs up to the previous row are kept"
    )
}

/// First DOF with a non-finite displacement, velocity or acceleration: (model particle, part
/// name).
fn find_nonfinite(parts: &[Part<'_>]) -> Option<(u32, &'static str)> {
    for p in parts {
        let n = p.domain.ndof;
        let s = p.state;
        for (k, ((u, v), a)) in s.u.iter().zip(&s.v).zip(&s.a).enumerate() {
            if !u.is_finite() || !v.is_finite() || !a.is_finite() {
                return Some((p.domain.global[k / n], p.name));
            }
        }
    }
    None
}

/// The particle with the largest translational speed (model id, speed [m/s]).
fn fastest(parts: &[Part<'_>]) -> (u32, f64) {
    let mut best = (0, -1.0);
    for p in parts {
        let n = p.domain.ndof;
        for (lp, v) in p.state.v.chunks(n).enumerate() {
            let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if s > best.1 {
                best = (p.domain.global[lp], s);
            }
        }
    }
    best
}
