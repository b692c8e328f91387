//! Time integrators and subdomain splitters: the traits, the partition a splitter returns,
//! and the per-domain state an integrator advances.

use crate::mesh::NO_TET;
use crate::model::{Domain, Model};

/// Which facets run with the short step: `in_s[k]` for model facet `k`.
///
/// Plain data: the engine validates it (one entry per facet) and derives the particles of
/// each side and the interface set from it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Partition {
    /// True for facets of the short-step subdomain S, false for L.
    pub in_s: Vec<bool>,
}

/// The partition with its derived particle sets.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PartitionInfo {
    /// Model facet ids of S.
    pub s_facets: Vec<u32>,
    /// Model facet ids of L.
    pub l_facets: Vec<u32>,
    /// Model particles touched by S facets.
    pub s_particles: Vec<u32>,
    /// Model particles touched by L facets, plus particles touched by no facet.
    pub l_particles: Vec<u32>,
    /// Model particles touched by both sides.
    pub interface: Vec<u32>,
}

impl Partition {
    /// Move into S every facet of a tet that has a facet in S, when a material reads the tet
    /// volumetric strain ε_V: ε_V of a tet is computed from its four nodes, and a domain
    /// holds a tet only if it holds all four, so a tet split between S and L would leave
    /// its facets without ε_V (the LDPM tet's twelve facets cover its six edges, so a tet
    /// whose facets are all in S has all its nodes in S). Returns the number of facets
    /// moved. Nothing moves for a model without volumetric coupling.
    pub fn close_over_tets(&mut self, model: &Model) -> usize {
        if !model.needs_volumetric_strain() || self.in_s.len() != model.facets.len() {
            return 0;
        }
        let mut tet_in_s = vec![false; model.tets.len()];
        for (k, &t) in model.facets.tet.iter().enumerate() {
            if t != NO_TET && self.in_s[k] {
                tet_in_s[t as usize] = true;
            }
        }
        let mut moved = 0;
        for (k, &t) in model.facets.tet.iter().enumerate() {
            if t != NO_TET && !self.in_s[k] && tet_in_s[t as usize] {
                self.in_s[k] = true;
                moved += 1;
            }
        }
        moved
    }

    /// Check the partition against the model and derive its particle sets.
    pub fn analyse(&self, model: &Model) -> Result<PartitionInfo, String> {
        let nf = model.facets.len();
        if self.in_s.len() != nf {
            return Err(format!(
                "the splitter assigned {} facets but the model has {nf}",
                self.in_s.len()
            ));
        }
        let np = model.n_particles();
        let (mut in_s, mut in_l) = (vec![false; np], vec![false; np]);
        let (mut s_facets, mut l_facets) = (Vec::new(), Vec::new());
        for k in 0..nf {
            let (i, j) = (model.facets.i[k] as usize, model.facets.j[k] as usize);
            if self.in_s[k] {
                s_facets.push(k as u32);
                in_s[i] = true;
                in_s[j] = true;
            } else {
                l_facets.push(k as u32);
                in_l[i] = true;
                in_l[j] = true;
            }
        }
        let mut s_particles = Vec::new();
        let mut l_particles = Vec::new();
        let mut interface = Vec::new();
        for p in 0..np {
            if in_s[p] {
                s_particles.push(p as u32);
            }
            if in_l[p] || !in_s[p] {
                l_particles.push(p as u32);
            }
            if in_s[p] && in_l[p] {
                interface.push(p as u32);
            }
        }
        Ok(PartitionInfo {
            s_facets,
            l_facets,
            s_particles,
            l_particles,
            interface,
        })
    }
}

/// What a splitter may use besides the model.
#[derive(Clone, Copy, Debug)]
pub struct SplitContext {
    /// The integrator's fine step Δt [s].
    pub dt: f64,
}

/// A plugin that decides which facets run with the short step.
pub trait SubdomainSplitter: Send + Sync {
    /// Partition the model's facets.
    fn split(&self, model: &Model, ctx: &SplitContext) -> Result<Partition, String>;
    /// The step ratio this splitter derives, if it derives one (e.g. from stable steps).
    fn suggested_ratio(&self, _model: &Model, _ctx: &SplitContext) -> Option<usize> {
        None
    }
}

/// Running totals of the energy ledger of one domain [J].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ledger {
    /// Work of the internal forces, ∫ f_int · du (elastic + dissipated).
    pub internal_work: f64,
    /// Work of loads and of reactions at prescribed DOFs, ∫ (f_ext + r) · du.
    pub external_work: f64,
    /// Work of the damping forces, ∫ c M v · du.
    pub damping_work: f64,
    /// Work of the interface multipliers on this domain, ∫ −Bᵀλ · du (GC only).
    pub interface_work: f64,
    /// Shadow kinetic energy at the start [J].
    pub initial_kinetic: f64,
}

/// The kinematic state of one domain and the force vectors of the last evaluation.
#[derive(Clone, Debug, Default)]
pub struct State {
    /// Displacements and rotations [m, rad].
    pub u: Vec<f64>,
    /// Velocities [m/s, rad/s].
    pub v: Vec<f64>,
    /// Accelerations [m/s², rad/s²].
    pub a: Vec<f64>,
    /// Displacement increment of the current step [m, rad].
    pub du: Vec<f64>,
    /// Internal forces [N, N·m].
    pub f_int: Vec<f64>,
    /// External forces [N, N·m].
    pub f_ext: Vec<f64>,
    /// Reactions at prescribed DOFs [N, N·m] (zero elsewhere).
    pub reaction: Vec<f64>,
    /// Energy ledger.
    pub ledger: Ledger,
    /// The step this domain is advanced with [s].
    pub dt: f64,
}

impl State {
    /// A zero state for `n` DOFs advanced with step `dt`.
    pub fn zeros(n: usize, dt: f64) -> Self {
        State {
            u: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            du: vec![0.0; n],
            f_int: vec![0.0; n],
            f_ext: vec![0.0; n],
            reaction: vec![0.0; n],
            ledger: Ledger::default(),
            dt,
        }
    }

    /// The three kinetic energies of [`State::kinetic`], [`State::half_step_kinetic`] and
    /// [`State::shadow_kinetic`] in one pass over the DOFs (the same bits as each alone), as
    /// the run loop checks them after every step.
    pub fn kinetic_energies(&self, mass: &[f64]) -> KineticEnergies {
        let (h, c) = (0.5 * self.dt, self.dt * self.dt / 8.0);
        let (mut plain, mut half, mut shadow) = (0.0, 0.0, 0.0);
        for (m, (v, a)) in mass.iter().zip(self.v.iter().zip(&self.a)) {
            let w = v + h * a;
            plain += m * v * v;
            half += m * w * w;
            shadow += m * (0.5 * v * v - c * a * a);
        }
        KineticEnergies {
            plain: 0.5 * plain,
            half_step: 0.5 * half,
            shadow,
        }
    }

    /// Kinetic energy ½ vᵀ M v [J].
    pub fn kinetic(&self, mass: &[f64]) -> f64 {
        0.5 * mass
            .iter()
            .zip(&self.v)
            .map(|(m, v)| m * v * v)
            .sum::<f64>()
    }

    /// Kinetic energy at the half step, ½ v_{n+½}ᵀ M v_{n+½} with v_{n+½} = v + ½Δt a [J]. On
    /// a stable linear run it stays below twice the conserved energy, whatever the step; on
    /// an unstable one it grows without bound.
    pub fn half_step_kinetic(&self, mass: &[f64]) -> f64 {
        let h = 0.5 * self.dt;
        0.5 * mass
            .iter()
            .zip(self.v.iter().zip(&self.a))
            .map(|(m, (v, a))| {
                let w = v + h * a;
                m * w * w
            })
            .sum::<f64>()
    }

    /// Shadow kinetic energy ½ vᵀ M v − (Δt²/8) aᵀ M a [J]: with the internal work it is
    /// conserved to round-off by central difference on a linear elastic system.
    pub fn shadow_kinetic(&self, mass: &[f64]) -> f64 {
        let c = self.dt * self.dt / 8.0;
        mass.iter()
            .zip(self.v.iter().zip(&self.a))
            .map(|(m, (v, a))| m * (0.5 * v * v - c * a * a))
            .sum()
    }
}

/// The kinetic energies of a state [J] ([`State::kinetic_energies`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KineticEnergies {
    /// ½ vᵀ M v.
    pub plain: f64,
    /// ½ v_{n+½}ᵀ M v_{n+½}, v_{n+½} = v + ½Δt a.
    pub half_step: f64,
    /// ½ vᵀ M v − (Δt²/8) aᵀ M a.
    pub shadow: f64,
}

/// One subdomain and its state, as an integrator exposes it.
#[derive(Clone, Copy)]
pub struct Part<'a> {
    /// Name for messages ("whole", "S", "L").
    pub name: &'static str,
    /// The domain.
    pub domain: &'a Domain,
    /// Its state.
    pub state: &'a State,
}

/// The parts of an integrator, held inline for one or two parts so that reading them in
/// the step loop allocates nothing; an integrator with more parts returns [`Parts::Many`].
/// Dereferences to `[Part]`.
#[derive(Clone, Default)]
pub enum Parts<'a> {
    /// No parts (before [`Integrator::setup`]).
    #[default]
    Empty,
    /// One domain (single-step integrators).
    One([Part<'a>; 1]),
    /// Two domains (S and L of a two-domain multi-time-step integrator).
    Two([Part<'a>; 2]),
    /// Any number of domains (allocates; for integrators with more than two).
    Many(Vec<Part<'a>>),
}

impl<'a> std::ops::Deref for Parts<'a> {
    type Target = [Part<'a>];
    fn deref(&self) -> &[Part<'a>] {
        match self {
            Parts::Empty => &[],
            Parts::One(p) => p,
            Parts::Two(p) => p,
            Parts::Many(p) => p,
        }
    }
}

impl<'a> From<Vec<Part<'a>>> for Parts<'a> {
    fn from(v: Vec<Part<'a>>) -> Self {
        Parts::Many(v)
    }
}

impl<'a> IntoIterator for Parts<'a> {
    type Item = Part<'a>;
    type IntoIter = PartsIter<'a>;
    fn into_iter(self) -> PartsIter<'a> {
        PartsIter {
            parts: self,
            next: 0,
        }
    }
}

impl<'a, 'b> IntoIterator for &'b Parts<'a> {
    type Item = &'b Part<'a>;
    type IntoIter = std::slice::Iter<'b, Part<'a>>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

/// Iterator over [`Parts`] by value.
pub struct PartsIter<'a> {
    parts: Parts<'a>,
    next: usize,
}

impl<'a> Iterator for PartsIter<'a> {
    type Item = Part<'a>;
    fn next(&mut self) -> Option<Part<'a>> {
        let p = self.parts.get(self.next).copied();
        self.next += 1;
        p
    }
}

/// A step size an integrator uses on a domain, to be checked against its stable step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepUse {
    /// Index of the part (as in [`Integrator::parts`]).
    pub part: usize,
    /// The step used on it [s].
    pub dt: f64,
}

/// Interface diagnostics of a multi-domain integrator.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct InterfaceReport {
    /// Work of the multipliers on both sides [J] (energy lost or gained at the interface).
    pub interface_energy: f64,
    /// Largest velocity jump across the interface [m/s].
    pub velocity_jump: f64,
    /// Largest displacement drift across the interface [m].
    pub displacement_drift: f64,
}

/// A time integrator.
pub trait Integrator: Send {
    /// The fine step Δt [s].
    fn fine_step(&self) -> f64;
    /// Time advanced by one call of [`Integrator::advance`] [s].
    fn macro_step(&self) -> f64;
    /// The step ratio m suggested by the scene's splitter
    /// ([`SubdomainSplitter::suggested_ratio`]), given once before [`Integrator::setup`]: a
    /// multi-time-step integrator whose scene leaves its ratio out uses it. Default: ignored.
    fn suggest_ratio(&mut self, _ratio: Option<usize>) {}
    /// Build domains and initial accelerations at t = 0.
    fn setup(&mut self, model: &Model, partition: &Partition) -> Result<(), String>;
    /// Advance from time `t` to `t + macro_step()`.
    fn advance(&mut self, t: f64);
    /// The domains and their states (read after every step: must not allocate for one or
    /// two parts).
    fn parts(&self) -> Parts<'_>;
    /// The step sizes used on each part.
    fn step_uses(&self) -> Vec<StepUse>;
    /// Interface diagnostics (multi-domain integrators).
    fn interface(&self) -> Option<InterfaceReport> {
        None
    }
    /// Lines for `ldpm check` describing what was built.
    fn describe(&self) -> Vec<String> {
        Vec::new()
    }
}

#[cfg(test)]
mod tests {
    use super::State;

    #[test]
    fn kinetic_energies_in_one_pass_are_the_same_bits_as_each_alone() {
        let n = 1000;
        let mut s = State::zeros(n, 3.7e-7);
        let mass: Vec<f64> = (0..n).map(|k| 1e-3 * (1.0 + (k % 7) as f64)).collect();
        for k in 0..n {
            let x = k as f64;
            s.v[k] = (0.37 * x).sin() * 1e-2;
            s.a[k] = (0.11 * x).cos() * 3e4;
        }
        let e = s.kinetic_energies(&mass);
        assert_eq!(e.plain.to_bits(), s.kinetic(&mass).to_bits());
        assert_eq!(e.half_step.to_bits(), s.half_step_kinetic(&mass).to_bits());
        assert_eq!(e.shadow.to_bits(), s.shadow_kinetic(&mass).to_bits());
        // At rest all three are +0, as each alone gives.
        let rest = State::zeros(n, 1e-7).kinetic_energies(&mass);
        assert_eq!(rest.plain.to_bits(), 0.0f64.to_bits());
        assert_eq!(rest.shadow.to_bits(), 0.0f64.to_bits());
    }
}
