//! Integrator "GravouilCombescure": multi-time-step explicit integration of subdomains coupled
//! by interface Lagrange multipliers (Gravouil & Combescure 2001, as in Kruis & Vorel 2023,
//! eqs. 4–33; DESIGN §6, §10), on any number of time levels by nested subcycling.
//!
//! # Two levels
//!
//! The splitter's plan gives the short-step subdomain S (level 0, fine step Δt) and the
//! long-step subdomain L (level 1, coarse step mΔt, m ≥ 1 an integer). A particle touched by
//! facets of both sides is an *interface particle*: it has one copy in each subdomain, and its
//! mass, rotational inertia and applied loads are split between the copies (see [`MassSplit`]).
//! Particles touched by no facet go to L. The Boolean matrices are B_L = +1, B_S = −1 on the
//! interface DOFs, so with lumped masses the interface matrix (eq. 32) is diagonal,
//! A_ii = mΔt γ_L / m_L,i + Δt γ_S / m_S,i.
//!
//! Per coarse step k → k+1 (`advance`):
//! 1. L: predictor u^L_{k+1} (eq. 7), internal and external forces, free acceleration
//!    ẅ^L_{k+1} = M_L⁻¹(f_ext − f_int) (eq. 10) and free velocity ẇ^L_{k+1} (eq. 19).
//! 2. For j = 0 … m−1, S: predictor u^S_{k,j+1} (eq. 13), forces over the S facets only, free
//!    ẅ^S, ẇ^S (eqs. 16, 23); interpolated free velocity of L,
//!    ẇ^L_{k,j+1} = (1 − (j+1)/m) ẇ^L_k + ((j+1)/m) ẇ^L_{k+1} (eq. 28);
//!    interface multiplier λ from A λ = B_L ẇ^L_{k,j+1} + B_S ẇ^S_{k,j+1} (eq. 33);
//!    link acceleration q̈^S = −M_S⁻¹ B_Sᵀ λ (eq. 17), a^S = ẅ^S + q̈^S,
//!    v^S = ẇ^S + Δt γ_S q̈^S (eqs. 24, 25).
//! 3. With λ of j+1 = m: q̈^L = −M_L⁻¹ B_Lᵀ λ (eq. 11), a^L = ẅ^L + q̈^L,
//!    v^L = ẇ^L + mΔt γ_L q̈^L (eqs. 20, 21).
//!
//! Internal forces of L are evaluated at coarse steps only, those of S at every fine step.
//! At t = 0 the interface is solved on the accelerations, so both copies start with the same
//! acceleration, and ẇ^L_0 = v^L_0 − mΔt γ_L q̈^L_0.
//!
//! # Many levels (nested subcycling)
//!
//! Levels 0 … K−1 run with steps Δt_k = M_k Δt, M_0 = 1, M_{k+1} = m_k M_k (`ratios`, or one
//! `ratio` for every pair, or the splitter's suggestions). The engine grades the plan
//! ([`ldpm_engine::plan::SplitPlan::grade`]) so that a particle is touched by facets of at most
//! two levels, and those adjacent: every interface particle lies on exactly one interface
//! k|k+1, with a copy on level k (the "S" side of that pair) and one on level k+1 (its "L"
//! side). Each pair is coupled exactly as the two-level scheme above, with Δt → Δt_k,
//! m → m_k, γ_S → γ_k, γ_L → γ_{k+1}: A_ii = Δt_{k+1} γ_{k+1} / m_{k+1,i} + Δt_k γ_k / m_{k,i}.
//! One step of level k from t to t + Δt_k (`step_level`), started by the coarsest level:
//! 1. level k: predictor, forces at t + Δt_k, free acceleration ẅ^k and free velocity ẇ^k;
//!    the free velocity on the interface k−1|k is kept as ẇ^k_{n+1} of that pair;
//! 2. if k > 0: m_{k−1} steps of level k−1 (each one this same procedure, recursively), each
//!    coupled to level k through ẇ^k interpolated between ẇ^k_n and ẇ^k_{n+1} (eq. 28);
//!    then level k's copies on the interface k−1|k take the link acceleration of the last
//!    multiplier (step 3 above);
//! 3. if k < K−1 (level k is substep j of m_k of a level-(k+1) step): the multiplier of the
//!    interface k|k+1 from A λ = ẇ^{k+1}_{n,j+1} − ẇ^k (eq. 33), and the link correction of
//!    level k's copies (step 2 above).
//!
//! Steps 2 and 3 act on disjoint DOFs (the interfaces k−1|k and k|k+1 share no particle), so
//! every pair of successive levels is exactly the two-level scheme; with two levels this is
//! the two-level algorithm operation for operation (the same bits), and with every ratio 1 it
//! is central difference to round-off. Internal forces of level k are evaluated once per step
//! of level k: per step of the coarsest level, level k costs Π_{j ≥ k} m_j facet updates per
//! facet. Each interface dissipates energy as in the two-level scheme (GC's interface work is
//! ≤ 0; reported summed over the interfaces). Levels of the plan with no facet are dropped (the
//! ratios on either side multiply), the coarsest level is always kept.
//!
//! Choices this implementation makes, beyond the paper:
//! - *Prescribed DOFs on the interface* are prescribed on both copies (same motion) and are
//!   dropped from the multiplier system (λ = 0 there), so they are not constrained twice; the
//!   reactions of the two copies add up to the reaction of the particle.
//! - *Mass-proportional damping* C = cM is solved implicitly in each free velocity, as central
//!   difference does; the link then changes velocity by Δtγ q̈/(1 + Δtγc), so the interface
//!   matrix uses m_i(1 + Δtγc) in place of m_i. With c = 0 this is the paper's scheme.
//! - *Energy ledger*: each domain accumulates the work of its interface force −Bᵀλ on its
//!   displacement increments (trapezoidal, like the other work terms), so the run's energy
//!   balance closes; −Σ W_iface is the energy the interfaces dissipate (≥ 0 for the GC
//!   scheme), reported as `interface_energy`.
//! - With γ > ½ the step is reported to the stability check as Δt√(2γ) (explicit Newmark
//!   β = 0 is stable for ωΔt ≤ √(2/γ)). γ_S applies to level 0, γ_L to every coarser level.
//! - A ratio suggested by the splitter is capped so that every level's step stays within 0.95
//!   of its guaranteed stable step as built (after the interface masses are split).
//! - *Distributed runs* (owner-computes, `ldpm_engine::dist::owner`): every level's explicit
//!   stages run over the particles a rank advances; the multipliers and the power terms are
//!   computed by the owners of the interface particles (the same rank on both copies), every
//!   rank receives every multiplier's λ and power terms and applies the link corrections
//!   itself where it advances the DOF (the owner's arithmetic on the same values), and the
//!   powers are added in the one-process lanes and order (the jump and drift are maxima): the
//!   one-process bits.
//! - With one level (no facet on finer levels) the integrator is central difference with the
//!   step of that level; with every ratio 1 and any plan it reproduces central difference to
//!   round-off.

// The per-DOF loops index several structure-of-arrays vectors at once, as the engine's
// explicit stages do.
#![allow(clippy::needless_range_loop)]

use ldpm_engine::checkpoint;
use ldpm_engine::exec::Exec;
use ldpm_engine::explicit;
use ldpm_engine::integrator::{
    BuildError, Gather, IntegratorSpec, Part, Parts, State, StepUse, Stepper,
};
use ldpm_engine::model::{Domain, Model};
use ldpm_engine::plan::SplitPlan;
use ldpm_engine::stability;

/// Interface diagnostics of a multi-level run (summed or maximised over the interfaces).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InterfaceReport {
    /// Work of the multipliers on both sides [J] (energy lost or gained at the interface).
    pub interface_energy: f64,
    /// Largest velocity jump across the interface now [m/s].
    pub velocity_jump: f64,
    /// Largest displacement drift across the interface now [m].
    pub displacement_drift: f64,
}

/// How the mass and inertia of an interface particle are split between its two copies.
///
/// Both rules give a copy the share w_side / (w_S + w_L) of the particle's mass, inertia and
/// loads, from the Gershgorin row bound r_side of the particle's DOFs in that side's facets
/// (largest over its DOFs, computed with the particle's full mass).
#[derive(Clone, Copy, Debug, Default, serde::Deserialize, PartialEq, Eq)]
pub enum MassSplit {
    /// w_side = r_side · Δt_side², with Δt_side the guaranteed stable step of that side's
    /// particles off the interface: each copy's Courant number relative to its own side is
    /// the same, so the interface lowers neither side's stable step when it can be avoided.
    /// When both sides have the same stable step this is [`MassSplit::Stiffness`].
    #[default]
    Balanced,
    /// w_side = r_side (DESIGN §6 hint): share ∝ stiffness share, so neither copy's stable
    /// step falls below the original particle's. The L copy then keeps the original (short)
    /// step, which limits mΔt when the interface particle is stiff on the S side.
    Stiffness,
}

ldpm_engine::plugin_params! {
    /// Gravouil–Combescure multi-time-step integrator on levels 0 (S, Δt), 1 (L, mΔt), …: the
    /// parameters. [`IntegratorSpec::build`] builds the running integrator.
    #[summary = "multi-time-step explicit integration (Gravouil-Combescure): level 0 (S) with dt, each coarser level with an integer multiple of the next finer step, successive levels coupled by interface Lagrange multipliers"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct GravouilCombescure {
        /// fine step of subdomain S
        pub dt: f64, unit "s";
        /// integer step ratio m >= 1 between every pair of successive levels (with two levels:
        /// L advances with m dt)
        pub ratio: Option<usize>, unit "-", optional "the splitter's suggested ratios";
        /// integer step ratios, one per pair of successive levels of the plan, finest first
        /// (level k + 1 advances with ratios[k] times the step of level k); not with `ratio`
        /// ([] = `ratio`, else the splitter's suggested ratios)
        pub ratios: Vec<usize> = [], unit "-";
        /// Newmark gamma of S, the finest level (0.5..1; > 0.5 adds numerical damping)
        pub gamma_s: f64 = 0.5, unit "-";
        /// Newmark gamma of L, every coarser level (0.5..1)
        pub gamma_l: f64 = 0.5, unit "-";
        /// mass-proportional damping coefficient c (C = c M)
        pub damping: f64 = 0.0, unit "1/s";
        /// interface mass split: Balanced (share ~ stiffness x stable step^2 of each side) or
        /// Stiffness (share ~ stiffness)
        pub mass_split: MassSplit = Balanced, unit "-";
    }
}

/// One time level: its subdomain, state and Newmark γ.
struct Sub {
    domain: Domain,
    state: State,
    gamma: f64,
}

/// The interface between a level (its "S" side, the finer) and the next coarser level (its
/// "L" side): the multiplier system over the free interface DOFs, and every interface DOF for
/// the diagnostics. Indices are flat DOF indices of the two domains.
#[derive(Default)]
struct Link {
    /// Step ratio m between the two sides.
    m: usize,
    /// Wall time of this link's corrections so far (multipliers, link accelerations) [s].
    seconds: f64,
    /// DOF in S of each multiplier.
    dof_s: Vec<usize>,
    /// DOF in L of each multiplier.
    dof_l: Vec<usize>,
    /// 1 / (m_S (1 + Δt γ_S c)): q̈^S = +λ k_S.
    k_s: Vec<f64>,
    /// 1 / (m_L (1 + mΔt γ_L c)): q̈^L = −λ k_L.
    k_l: Vec<f64>,
    /// 1 / A_ii with A_ii = mΔt γ_L k_L + Δt γ_S k_S.
    a_inv: Vec<f64>,
    /// Free velocity of L at the start of its step, ẇ^L_k.
    w_l_k: Vec<f64>,
    /// Free velocity of L at the end of its step, ẇ^L_{k+1}.
    w_l_k1: Vec<f64>,
    /// Multiplier λ of the last S step (force +λ on S).
    lambda_s: Vec<f64>,
    /// Multiplier λ_k of the last L step (force −λ on L).
    lambda_l: Vec<f64>,
    /// Every interface DOF (including prescribed ones): (S DOF, L DOF).
    all: Vec<(usize, usize)>,
    /// The interface DOFs prescribed on both copies (dropped from the multiplier system).
    pinned: Vec<(usize, usize)>,
    /// Interface power Σ λ_i du_i of the next S step (force +λ), taken when λ is set: the
    /// predictor's du = Δt v + ½Δt² a of a multiplier DOF is known then, since nothing else
    /// moves it before the next predictor.
    next_power_s: f64,
    /// The same for the next L step (force −λ): −Σ λ_i du_i.
    next_power_l: f64,
    /// Largest velocity jump at an L step so far [m/s].
    max_jump: f64,
    /// Largest displacement drift at an L step so far [m].
    max_drift: f64,
    /// Interface particles.
    particles: usize,
    /// (min, max, mean) share of the S copies' mass.
    share_s: (f64, f64, f64),
}

/// What setup built, for `describe`.
struct Built {
    /// Where the ratios come from.
    ratio_source: &'static str,
    /// Particles touched by no facet (on the coarsest level).
    untouched: usize,
    /// The plan level of each level built (levels with no facet are dropped).
    plan_level: Vec<usize>,
}

/// The running Gravouil–Combescure integrator: the levels (finest first), the interfaces
/// between successive levels and the parameters it was built with.
pub struct GravouilCombescureStepper {
    /// The parameters.
    spec: GravouilCombescure,
    /// The levels, finest first; the last one is the coarsest (the whole model with one).
    levels: Vec<Sub>,
    /// Interface k couples level k (S side) and level k + 1 (L side).
    links: Vec<Link>,
    /// Step multiple M_k of each level: its step is M_k Δt.
    multiples: Vec<usize>,
    built: Built,
}

/// Part names: two levels are S and L, one level is L, more are D0, D1, ….
const NAMES: [&str; 16] = [
    "D0", "D1", "D2", "D3", "D4", "D5", "D6", "D7", "D8", "D9", "D10", "D11", "D12", "D13", "D14",
    "D15",
];

impl GravouilCombescure {
    /// A GC integrator with fine step `dt` [s], ratio `ratio` between every pair of successive
    /// levels (None: the splitter's), γ_S = γ_L = ½, no damping and the balanced mass split.
    pub fn new(dt: f64, ratio: Option<usize>) -> Self {
        GravouilCombescure {
            dt,
            ratio,
            ratios: Vec::new(),
            gamma_s: 0.5,
            gamma_l: 0.5,
            damping: 0.0,
            mass_split: MassSplit::Balanced,
        }
    }

    /// Ranges: Δt > 0 finite, ratios ≥ 1 and not both `ratio` and `ratios`, γ_S and γ_L in
    /// [½, 1], c ≥ 0 finite.
    fn check(&self) -> Result<(), String> {
        if !(self.dt > 0.0 && self.dt.is_finite()) {
            return Err(format!("dt must be > 0 s, got {}", self.dt));
        }
        if self.ratio == Some(0) {
            return Err("ratio must be an integer >= 1, got 0".into());
        }
        if let Some(k) = self.ratios.iter().position(|&r| r == 0) {
            return Err(format!("ratios[{k}] must be an integer >= 1, got 0"));
        }
        if self.ratio.is_some() && !self.ratios.is_empty() {
            return Err(
                "give ratio (one for every pair of levels) or ratios (one per pair), not both"
                    .into(),
            );
        }
        for (name, g) in [("gamma_s", self.gamma_s), ("gamma_l", self.gamma_l)] {
            if !(0.5..=1.0).contains(&g) {
                return Err(format!("{name} must be in [0.5, 1], got {g}"));
            }
        }
        ldpm_engine::validate::value("damping", self.damping, &ldpm_engine::validate::DAMPING)?;
        Ok(())
    }

    /// Newmark γ of plan level `l` of a plan of `n` levels: γ_S on level 0 of two or more,
    /// γ_L elsewhere (a plan of one level is L).
    fn gamma(&self, l: usize, n: usize) -> f64 {
        if l == 0 && n >= 2 {
            self.gamma_s
        } else {
            self.gamma_l
        }
    }

    /// The ratio between plan levels k and k + 1 for a plan of `n` levels with the splitter's
    /// suggestions `suggested`, and where the ratios come from.
    fn plan_ratios(
        &self,
        suggested: &[Option<usize>],
    ) -> Result<(Vec<usize>, &'static str), BuildError> {
        let n = suggested.len();
        if !self.ratios.is_empty() {
            if self.ratios.len() != n {
                return Err(BuildError::Invalid(format!(
                    "ratios lists {} values but the plan has {} levels, so {} ratios",
                    self.ratios.len(),
                    n + 1,
                    n
                )));
            }
            return Ok((self.ratios.clone(), "given"));
        }
        if let Some(m) = self.ratio {
            return Ok((vec![m; n], "given"));
        }
        let mut out = Vec::with_capacity(n);
        for (k, r) in suggested.iter().enumerate() {
            match r {
                Some(m) if *m >= 1 => out.push(*m),
                _ if n == 1 => {
                    return Err(BuildError::Invalid(
                        "ratio is not given and the splitter suggests none: set ratio: m (an integer >= 1)"
                            .into(),
                    ))
                }
                _ => {
                    return Err(BuildError::Invalid(format!(
                        "ratio is not given and the splitter suggests none between levels {k} and {}: set ratio: m or ratios: [..] (integers >= 1)",
                        k + 1
                    )))
                }
            }
        }
        Ok((out, "suggested by the splitter"))
    }
}

impl GravouilCombescureStepper {
    /// The ratio m in use between the two finest levels built (with one level: its step
    /// multiple).
    pub fn ratio_in_use(&self) -> usize {
        self.links.first().map_or(self.multiples[0], |l| l.m)
    }

    /// Step multiple M_k of each level built, finest first: level k advances with M_k Δt.
    pub fn multiples(&self) -> &[usize] {
        &self.multiples
    }

    /// Largest velocity jump |v_L − v_S| and displacement drift |u_L − u_S| over the interface
    /// DOFs seen at the coarse-side steps so far, over every interface [m/s, m].
    pub fn interface_extremes(&self) -> (f64, f64) {
        self.links.iter().fold((0.0, 0.0), |(j, d), l| {
            (f64::max(j, l.max_jump), f64::max(d, l.max_drift))
        })
    }

    /// Number of multipliers (free interface DOFs) and of interface DOFs prescribed on both
    /// copies, over every interface.
    pub fn multiplier_count(&self) -> (usize, usize) {
        self.links
            .iter()
            .fold((0, 0), |(f, p), l| (f + l.dof_s.len(), p + l.pinned.len()))
    }

    /// Interface diagnostics now (None with one level).
    pub fn interface(&self) -> Option<InterfaceReport> {
        if self.links.is_empty() {
            return None;
        }
        let (mut jump, mut drift) = (0.0f64, 0.0f64);
        for (k, link) in self.links.iter().enumerate() {
            let (s, l) = (&self.levels[k].state, &self.levels[k + 1].state);
            for &(is, il) in &link.all {
                jump = jump.max((l.v[il] - s.v[is]).abs());
                drift = drift.max((l.u[il] - s.u[is]).abs());
            }
        }
        let work = self
            .levels
            .iter()
            .map(|l| l.state.ledger.interface_work)
            .reduce(|a, b| a + b)
            .unwrap_or(0.0);
        Some(InterfaceReport {
            interface_energy: -work,
            velocity_jump: jump,
            displacement_drift: drift,
        })
    }
}

/// Predictor (eqs. 7, 13): u += Δt v + ½Δt² a, v ← v + Δt(1 − γ) a, prescribed DOFs from
/// their motion; the first half of the internal, external, damping and interface work.
/// `iface_power` is Σ g_i du_i of the interface force g at the start of the step (see
/// [`next_power`]).
fn predict(d: &Domain, s: &mut State, gamma: f64, t_new: f64, damping: f64, iface_power: f64) {
    explicit::predict_gamma(d, s, t_new, damping, gamma);
    s.ledger.interface_work += 0.5 * iface_power;
}

/// Σ λ_i du_i over the multiplier DOFs `dofs` with the increments the next predictor will
/// take, du = Δt v + ½Δt² a (the same expression, so the same bits).
fn next_power(s: &State, dofs: &[usize], lambda: &[f64]) -> f64 {
    let (dt, hdt) = (s.dt, 0.5 * s.dt * s.dt);
    let (v, a) = (&s.v[..], &s.a[..]);
    let mut power = [0.0; 4];
    for (i, (&d, &l)) in dofs.iter().zip(lambda).enumerate() {
        power[i % 4] += l * (dt * v[d] + hdt * a[d]);
    }
    lanes(power)
}

/// The lanes of a sum, added in a fixed order.
fn lanes(w: [f64; 4]) -> f64 {
    (w[0] + w[1]) + (w[2] + w[3])
}

/// The sum of the interface powers of a level's two interfaces (the one it is the L side of,
/// the one it is the S side of), each when present: a missing one adds nothing, not even +0.
fn both(below: Option<f64>, above: Option<f64>) -> f64 {
    match (below, above) {
        (Some(a), Some(b)) => a + b,
        (Some(a), None) | (None, Some(a)) => a,
        (None, None) => 0.0,
    }
}

/// Free acceleration and velocity (eqs. 10, 19 / 16, 23) with damping solved implicitly:
/// ẇ = (v_pred + Δtγ a_f) / (1 + Δtγc), ẅ = a_f − cẇ, a_f = M⁻¹(f_ext − f_int). Stored in
/// `s.v`, `s.a`. Prescribed DOFs take their motion and reaction, and the second half of the
/// internal and external work is added (neither changes with the link correction, which
/// acts on free DOFs only); [`finish`] adds the rest once the link has corrected `s.v`.
fn free(d: &Domain, s: &mut State, gamma: f64, t_new: f64, damping: f64) {
    explicit::correct_gamma(d, s, t_new, damping, gamma);
}

/// After the link correction: second half of the damping work and of the interface work
/// (`iface_power`: Σ g_i du_i with the new interface force).
fn finish(d: &Domain, s: &mut State, damping: f64, iface_power: f64) {
    explicit::damping_work(d, s, damping);
    s.ledger.interface_work += 0.5 * iface_power;
}

/// Largest row of `rows` over the DOFs `base..base + n`.
fn row_max(rows: &[f64], base: usize, n: usize) -> f64 {
    rows[base..base + n].iter().copied().fold(0.0, f64::max)
}

/// Largest Gershgorin row over the DOFs of particles not flagged in `skip` (local ids).
fn bulk_omega2(d: &Domain, rows: &[f64], skip: &[bool]) -> f64 {
    let n = d.ndof;
    (0..d.n_particles())
        .filter(|&lp| !skip[lp])
        .map(|lp| row_max(rows, lp * n, n))
        .fold(0.0, f64::max)
}

fn local_of(d: &Domain, p: u32) -> usize {
    d.local_particle(p)
        .expect("interface particle in both domains")
}

impl IntegratorSpec for GravouilCombescure {
    fn fine_step(&self) -> f64 {
        self.dt
    }

    fn with_fine_step(&self, dt: f64) -> Option<Box<dyn IntegratorSpec>> {
        Some(Box::new(GravouilCombescure { dt, ..self.clone() }))
    }

    fn build(
        &self,
        model: &Model,
        plan: &SplitPlan,
        _exec: &Exec,
    ) -> Result<Box<dyn Stepper>, BuildError> {
        Ok(Box::new(self.stepper(model, plan)?))
    }
}

/// (min, max, mean) share of the S copies' mass on one interface.
type ShareStats = (f64, f64, f64);

/// One level of the plan as it will be built.
struct LevelPlan {
    /// Plan level.
    plan_level: usize,
    /// Newmark γ.
    gamma: f64,
    /// Model facet ids.
    facets: Vec<u32>,
    /// Particles touched by no facet (coarsest level only).
    extra: Vec<u32>,
    /// Step multiple M.
    multiple: usize,
    /// The ratio to the next coarser level built came from the splitter (it may be capped).
    suggested: bool,
}

impl GravouilCombescure {
    /// Build the running integrator on a plan of any number of levels (one: the L side of two
    /// levels with an empty S, i.e. central difference with mΔt on the whole model; two: level 0 = S with Δt, level 1 = L with
    /// mΔt; more: nested subcycling), with initial accelerations at t = 0. A plan that is not
    /// graded (a particle on levels that are not adjacent) is closed and graded here first
    /// ([`SplitPlan::close`]); `ldpm run` hands over plans already graded.
    pub fn stepper(
        &self,
        model: &Model,
        plan: &SplitPlan,
    ) -> Result<GravouilCombescureStepper, BuildError> {
        let graded;
        let plan = if plan.n_levels > 2 {
            let mut p = plan.clone();
            p.validate(model)?;
            p.close(model);
            graded = p;
            &graded
        } else {
            plan
        };
        let levels = plan.levels(model)?;
        // A plan of one level is the L side of two levels with an empty S: it runs with m dt.
        let single = [None];
        let suggested = if plan.n_levels == 1 {
            &single[..]
        } else {
            &plan.ratios[..]
        };
        let (ratios, ratio_source) = self.plan_ratios(suggested)?;
        // Step multiples of the plan's levels; levels with no facet are dropped, except the
        // coarsest.
        let mut multiple = if plan.n_levels == 1 { ratios[0] } else { 1 };
        let mut kept: Vec<LevelPlan> = Vec::new();
        let last = levels.len() - 1;
        for (l, level) in levels.into_iter().enumerate() {
            if l > 0 {
                multiple = multiple.checked_mul(ratios[l - 1]).ok_or_else(|| {
                    BuildError::Invalid(format!(
                        "the product of the ratios overflows at level {l}: {ratios:?}"
                    ))
                })?;
                if let Some(prev) = kept.last_mut() {
                    prev.suggested |= ratio_source != "given";
                }
            }
            if level.facets.is_empty() && l < last {
                continue;
            }
            let extra = if l == last {
                untouched(model)
            } else {
                Vec::new()
            };
            kept.push(LevelPlan {
                plan_level: l,
                gamma: self.gamma(l, plan.n_levels),
                facets: level.facets,
                extra,
                multiple,
                suggested: false,
            });
        }
        self.stepper_on(model, kept, ratio_source)
    }

    fn stepper_on(
        &self,
        model: &Model,
        mut kept: Vec<LevelPlan>,
        ratio_source: &'static str,
    ) -> Result<GravouilCombescureStepper, BuildError> {
        let c = self.damping;
        let dt = self.dt;
        let untouched_n = kept.last().map_or(0, |l| l.extra.len());
        let mut built = Built {
            ratio_source,
            untouched: untouched_n,
            plan_level: kept.iter().map(|l| l.plan_level).collect(),
        };
        if kept.len() == 1 {
            // One level: central difference with its step.
            let lp = &kept[0];
            let big = lp.multiple as f64 * dt;
            let mut d = Domain::subset(model, &lp.facets, &lp.extra, &|_| 1.0);
            let mut s = State::zeros(d.n_dofs(), big);
            explicit::initialize(&mut d, &mut s, 0.0, c);
            return Ok(GravouilCombescureStepper {
                spec: self.clone(),
                levels: vec![Sub {
                    domain: d,
                    state: s,
                    gamma: lp.gamma,
                }],
                links: Vec::new(),
                multiples: vec![lp.multiple],
                built,
            });
        }
        let np = model.n_particles();
        // The interface particles of each pair of successive levels.
        let sets: Vec<Vec<bool>> = kept
            .iter()
            .map(|lp| {
                let mut on = vec![false; np];
                for &f in &lp.facets {
                    on[model.facets.i[f as usize] as usize] = true;
                    on[model.facets.j[f as usize] as usize] = true;
                }
                on
            })
            .collect();
        let interfaces: Vec<Vec<u32>> = (0..kept.len() - 1)
            .map(|k| {
                (0..np as u32)
                    .filter(|&p| sets[k][p as usize] && sets[k + 1][p as usize])
                    .collect()
            })
            .collect();
        // `stepper` hands over a graded plan: no particle is on more than two levels.
        let (shares, stats) = self.interface_shares(model, &kept, &interfaces);
        let mut domains: Vec<Domain> = kept
            .iter()
            .zip(&shares)
            .map(|(lp, share)| Domain::subset(model, &lp.facets, &lp.extra, &|p| share[p as usize]))
            .collect();
        // Suggested ratios come from local stable steps before the interface masses are split:
        // keep each level's step within 0.95 of its guaranteed stable step as built.
        let given: Vec<usize> = kept.iter().map(|l| l.multiple).collect();
        for k in 1..kept.len() {
            let prev = kept[k - 1].multiple;
            let mut r = given[k] / given[k - 1];
            if kept[k - 1].suggested {
                let g = kept[k].gamma;
                let bound = stability::gershgorin(&domains[k]).dt / (2.0 * g).sqrt();
                let cap = ((0.95 * bound / dt).floor() as usize).max(1);
                let cap_r = (cap / prev).max(1);
                if cap_r < r {
                    r = cap_r;
                    built.ratio_source = if kept.len() == 2 {
                        "suggested by the splitter, capped at 0.95 of L's stable step"
                    } else {
                        "suggested by the splitter, capped at 0.95 of each level's stable step"
                    };
                }
            }
            kept[k].multiple = prev * r;
        }
        let mut states: Vec<State> = Vec::with_capacity(kept.len());
        for (lp, d) in kept.iter().zip(domains.iter_mut()) {
            let mut s = State::zeros(d.n_dofs(), lp.multiple as f64 * dt);
            explicit::initialize(d, &mut s, 0.0, c);
            states.push(s);
        }
        let mut links = Vec::with_capacity(kept.len() - 1);
        for k in 0..kept.len() - 1 {
            let (gs, gl) = (kept[k].gamma, kept[k + 1].gamma);
            let (fine, coarse) = (states[k].dt, states[k + 1].dt);
            let mut link = self.link(
                (&domains[k], gs, fine),
                (&domains[k + 1], gl, coarse),
                &interfaces[k],
                model.ndof(),
            );
            link.m = kept[k + 1].multiple / kept[k].multiple;
            link.share_s = stats[k];
            let (lo, hi) = states.split_at_mut(k + 1);
            self.couple_initial(
                &mut link,
                (&domains[k], &mut lo[k]),
                (&domains[k + 1], &mut hi[0]),
                gl,
            );
            links.push(link);
        }
        for (d, s) in domains.iter().zip(states.iter_mut()) {
            s.ledger.initial_kinetic = s.shadow_kinetic(&d.mass);
        }
        let levels = kept
            .iter()
            .zip(domains.into_iter().zip(states))
            .map(|(lp, (domain, state))| Sub {
                domain,
                state,
                gamma: lp.gamma,
            })
            .collect();
        Ok(GravouilCombescureStepper {
            spec: self.clone(),
            levels,
            links,
            multiples: kept.iter().map(|l| l.multiple).collect(),
            built,
        })
    }

    /// The share of each particle's mass, inertia and loads on each level ([`MassSplit`]):
    /// for an interface particle of levels k and k + 1, from the Gershgorin rows of each side
    /// with full masses; 1 for particles off the interfaces. Also (min, max, mean) of the S
    /// shares of each interface.
    fn interface_shares(
        &self,
        model: &Model,
        kept: &[LevelPlan],
        interfaces: &[Vec<u32>],
    ) -> (Vec<Vec<f64>>, Vec<ShareStats>) {
        let np = model.n_particles();
        let nd = model.ndof();
        let full: Vec<Domain> = kept
            .iter()
            .map(|lp| Domain::subset(model, &lp.facets, &lp.extra, &|_| 1.0))
            .collect();
        let rows: Vec<Vec<f64>> = full.iter().map(stability::gershgorin_rows).collect();
        let mut is_iface = vec![false; np];
        for p in interfaces.iter().flatten() {
            is_iface[*p as usize] = true;
        }
        // Each level's largest ω² off the interfaces (with no stiffness: 2/step).
        let w2: Vec<f64> = full
            .iter()
            .zip(&rows)
            .zip(kept)
            .map(|((d, r), lp)| {
                let skip: Vec<bool> = d.global.iter().map(|&p| is_iface[p as usize]).collect();
                let w2 = bulk_omega2(d, r, &skip);
                if w2 > 0.0 {
                    w2
                } else {
                    (2.0 / (lp.multiple as f64 * self.dt)).powi(2)
                }
            })
            .collect();
        let mut shares = vec![vec![1.0; np]; kept.len()];
        let mut stats = Vec::with_capacity(interfaces.len());
        for (k, iface) in interfaces.iter().enumerate() {
            let (mut lo, mut hi, mut sum) = (f64::INFINITY, 0.0f64, 0.0);
            for &p in iface {
                let rs = row_max(&rows[k], local_of(&full[k], p) * nd, nd);
                let rl = row_max(&rows[k + 1], local_of(&full[k + 1], p) * nd, nd);
                let (ws, wl) = match self.mass_split {
                    MassSplit::Balanced => (rs / w2[k], rl / w2[k + 1]),
                    MassSplit::Stiffness => (rs, rl),
                };
                let f = if ws + wl > 0.0 {
                    (ws / (ws + wl)).clamp(1e-3, 1.0 - 1e-3)
                } else {
                    0.5
                };
                shares[k][p as usize] = f;
                shares[k + 1][p as usize] = 1.0 - f;
                lo = lo.min(f);
                hi = hi.max(f);
                sum += f;
            }
            stats.push(if iface.is_empty() {
                (0.0, 0.0, 0.0)
            } else {
                (lo, hi, sum / iface.len() as f64)
            });
        }
        (shares, stats)
    }

    /// The multiplier system over the interface DOFs of S (`ds`, its γ and step) and L (`dl`)
    /// that are not prescribed: A_ii = Δt_L γ_L k_L + Δt_S γ_S k_S with
    /// k = 1 / (m (1 + Δt γ c)); prescribed interface DOFs are pinned (prescribed on both
    /// copies, no multiplier).
    fn link(
        &self,
        (ds, gamma_s, dt): (&Domain, f64, f64),
        (dl, gamma_l, big): (&Domain, f64, f64),
        interface: &[u32],
        nd: usize,
    ) -> Link {
        let c = self.damping;
        // The multiplier system: every interface DOF that is not prescribed.
        let mut link = Link {
            seconds: 0.0,
            particles: interface.len(),
            ..Link::default()
        };
        let mut pres_s = vec![false; ds.n_dofs()];
        for p in &ds.prescribed {
            pres_s[p.dof] = true;
        }
        let mut pres_l = vec![false; dl.n_dofs()];
        for p in &dl.prescribed {
            pres_l[p.dof] = true;
        }
        for &p in interface {
            let (bs, bl) = (local_of(ds, p) * nd, local_of(dl, p) * nd);
            for d in 0..nd {
                let (is, il) = (bs + d, bl + d);
                link.all.push((is, il));
                if pres_s[is] || pres_l[il] {
                    link.pinned.push((is, il));
                    continue;
                }
                let k_s = 1.0 / (ds.mass[is] * (1.0 + dt * gamma_s * c));
                let k_l = 1.0 / (dl.mass[il] * (1.0 + big * gamma_l * c));
                link.dof_s.push(is);
                link.dof_l.push(il);
                link.k_s.push(k_s);
                link.k_l.push(k_l);
                link.a_inv
                    .push(1.0 / (big * gamma_l * k_l + dt * gamma_s * k_s));
            }
        }
        link
    }

    /// The coupling at t = 0, on the accelerations: a^L = ẅ^L − λ/m_L = a^S = ẅ^S + λ/m_S, so
    /// both copies start with the same acceleration; ẇ^L_0 = v^L_0 − Δt_L γ_L q̈^L_0.
    fn couple_initial(
        &self,
        link: &mut Link,
        (ds, ss): (&Domain, &mut State),
        (dl, sl): (&Domain, &mut State),
        gamma_l: f64,
    ) {
        let big = sl.dt;
        let n = link.dof_s.len();
        link.lambda_s = vec![0.0; n];
        link.lambda_l = vec![0.0; n];
        link.w_l_k = vec![0.0; n];
        link.w_l_k1 = vec![0.0; n];
        for i in 0..n {
            let (is, il) = (link.dof_s[i], link.dof_l[i]);
            let (ms, ml) = (ds.mass[is], dl.mass[il]);
            let lam = (sl.a[il] - ss.a[is]) / (1.0 / ml + 1.0 / ms);
            let q_l = -lam / ml;
            sl.a[il] += q_l;
            ss.a[is] += lam / ms;
            link.lambda_s[i] = lam;
            link.lambda_l[i] = lam;
            link.w_l_k[i] = sl.v[il] - big * gamma_l * q_l;
        }
        link.next_power_s = next_power(ss, &link.dof_s, &link.lambda_s);
        link.next_power_l = -next_power(sl, &link.dof_l, &link.lambda_l);
    }
}

/// Particles touched by no facet, ascending.
fn untouched(model: &Model) -> Vec<u32> {
    let np = model.n_particles();
    let mut touched = vec![false; np];
    for k in 0..model.facets.len() {
        touched[model.facets.i[k] as usize] = true;
        touched[model.facets.j[k] as usize] = true;
    }
    (0..np as u32).filter(|&p| !touched[p as usize]).collect()
}

/// [`correct_fine`] in an owner-computes run: the rank owning a multiplier's particle (the
/// same rank in every level: particles are owned by key ranges) computes λ and its power terms;
/// every rank receives every multiplier's λ and power terms, applies S's link correction
/// where it advances the DOF (the owner's arithmetic on the same values, so the same bits),
/// and adds the powers in the one-process lanes (multiplier i in lane i mod 4, ascending i).
fn correct_fine_owned(s: &mut Sub, link: &mut Link, j: usize, m: usize) -> f64 {
    let (x, adv) = s.domain.owner_computes().expect("an owner-computes domain");
    let nd = s.domain.ndof;
    let hs = s.state.dt * s.gamma;
    let alpha = (j + 1) as f64 / m as f64;
    let st = &mut s.state;
    let (step, hdt) = (st.dt, 0.5 * st.dt * st.dt);
    let mut mine = Vec::new();
    for (i, &d) in link.dof_s.iter().enumerate() {
        if !adv.owned.contains(&(d / nd)) {
            continue;
        }
        let w_l = (1.0 - alpha) * link.w_l_k[i] + alpha * link.w_l_k1[i];
        let lambda = (w_l - st.v[d]) * link.a_inv[i];
        let q = lambda * link.k_s[i];
        let (a, v) = (st.a[d] + q, st.v[d] + hs * q);
        let power = lambda * st.du[d];
        let next = lambda * (step * v + hdt * a);
        mine.extend([i as f64, lambda, power, next]);
    }
    let rows = x.all_gather_rows(&mine, 4);
    assert_eq!(rows.len() / 4, link.dof_s.len(), "every multiplier once");
    let (mut power, mut next) = ([0.0; 4], [0.0; 4]);
    for r in rows.chunks_exact(4) {
        let i = r[0] as usize;
        let d = link.dof_s[i];
        let lambda = r[1];
        link.lambda_s[i] = lambda;
        if adv.advanced.contains(&(d / nd)) {
            let q = lambda * link.k_s[i];
            st.a[d] += q;
            st.v[d] += hs * q;
        }
        power[i % 4] += r[2];
        next[i % 4] += r[3];
    }
    link.next_power_s = lanes(next);
    lanes(power)
}

/// [`correct_coarse`] in an owner-computes run: every rank applies L's link correction where
/// it advances the DOF (λ is known everywhere after [`correct_fine_owned`]); the owners compute
/// the power terms and extremes of their multipliers (and pinned interface DOFs), which every
/// rank receives and adds in multiplier order.
fn correct_coarse_owned(l: &mut Sub, s: &Sub, link: &mut Link) -> f64 {
    let (x, adv) = l.domain.owner_computes().expect("an owner-computes domain");
    let nd = l.domain.ndof;
    let hl = l.state.dt * l.gamma;
    let st = &mut l.state;
    let (step, hdt) = (st.dt, 0.5 * st.dt * st.dt);
    let (vs, us) = (&s.state.v[..], &s.state.u[..]);
    let (mut jump, mut drift) = (0.0f64, 0.0f64);
    let mut mine = Vec::new();
    for (i, (&d, &ds)) in link.dof_l.iter().zip(&link.dof_s).enumerate() {
        let lambda = link.lambda_s[i];
        link.lambda_l[i] = lambda;
        if !adv.advanced.contains(&(d / nd)) {
            continue;
        }
        let q = -lambda * link.k_l[i];
        st.a[d] += q;
        st.v[d] += hl * q;
        if adv.owned.contains(&(d / nd)) {
            let (a, v) = (st.a[d], st.v[d]);
            let power = lambda * st.du[d];
            let next = lambda * (step * v + hdt * a);
            jump = jump.max((v - vs[ds]).abs());
            drift = drift.max((st.u[d] - us[ds]).abs());
            mine.extend([i as f64, power, next]);
        }
    }
    for &(is, il) in &link.pinned {
        if adv.owned.contains(&(il / nd)) {
            jump = jump.max((st.v[il] - vs[is]).abs());
            drift = drift.max((st.u[il] - us[is]).abs());
        }
    }
    // The extremes are maxima: any order of the ranks gives the one-process value.
    mine.extend([-1.0, jump, drift]);
    let rows = x.all_gather_rows(&mine, 3);
    let ([jump, drift], rows) = ldpm_engine::dist::rank_maxima(&rows, 3);
    let (mut power, mut next) = (0.0, 0.0);
    for r in rows.chunks_exact(3) {
        power += r[1];
        next += r[2];
    }
    assert_eq!(rows.len() / 3, link.dof_l.len(), "every multiplier once");
    link.next_power_l = -next;
    std::mem::swap(&mut link.w_l_k, &mut link.w_l_k1);
    link.max_jump = link.max_jump.max(jump);
    link.max_drift = link.max_drift.max(drift);
    -power
}

/// The S side's correction at substep `j` of `m`: the multiplier from the interpolated free
/// velocity of L (eqs. 28, 33), the link acceleration and velocity of S (eqs. 17, 24, 25).
/// Returns the interface power Σ λ du of this step; sets the link's next S power.
fn correct_fine(s: &mut Sub, link: &mut Link, j: usize, m: usize) -> f64 {
    if s.domain.advance().is_some() {
        return correct_fine_owned(s, link, j, m);
    }
    let hs = s.state.dt * s.gamma;
    let alpha = (j + 1) as f64 / m as f64;
    let st = &mut s.state;
    let (step, hdt) = (st.dt, 0.5 * st.dt * st.dt);
    let (v, a, du) = (&mut st.v[..], &mut st.a[..], &st.du[..]);
    let (mut power, mut next) = ([0.0; 4], [0.0; 4]);
    // Multiplier (DOF d, λ out, ẇ^L_k, ẇ^L_{k+1}, 1/A, k_S) summed in lane l.
    macro_rules! multiplier {
        ($l:expr, $d:expr, $lambda:expr, $w_k:expr, $w_k1:expr, $a_inv:expr, $k_s:expr) => {{
            let d = $d;
            // ẇ^L_{k,j+1} (eq. 28) and λ (eq. 33): A λ = ẇ^L − ẇ^S.
            let w_l = (1.0 - alpha) * $w_k + alpha * $w_k1;
            let lambda = (w_l - v[d]) * $a_inv;
            *$lambda = lambda;
            // Link acceleration q̈^S = −M_S⁻¹ B_Sᵀ λ (eq. 17), v^S = ẇ^S + Δtγ_S q̈^S.
            let q = lambda * $k_s;
            a[d] += q;
            v[d] += hs * q;
            // Interface power of the force +λ on S, over this step and the next.
            power[$l] += lambda * du[d];
            next[$l] += lambda * (step * v[d] + hdt * a[d]);
        }};
    }
    // Multiplier i in lane i mod 4: four addition chains, not one.
    let n = link.dof_s.len();
    let body = n - n % 4;
    let (dofs, lambdas) = (&link.dof_s[..n], &mut link.lambda_s[..n]);
    let (w_k, w_k1) = (&link.w_l_k[..n], &link.w_l_k1[..n]);
    let (a_inv, k_s) = (&link.a_inv[..n], &link.k_s[..n]);
    let blocks = dofs[..body]
        .chunks_exact(4)
        .zip(lambdas[..body].chunks_exact_mut(4))
        .zip(
            w_k[..body]
                .chunks_exact(4)
                .zip(w_k1[..body].chunks_exact(4)),
        )
        .zip(
            a_inv[..body]
                .chunks_exact(4)
                .zip(k_s[..body].chunks_exact(4)),
        );
    for (((d, lam), (wk, wk1)), (ai, ks)) in blocks {
        for l in 0..4 {
            multiplier!(l, d[l], &mut lam[l], wk[l], wk1[l], ai[l], ks[l]);
        }
    }
    for i in body..n {
        multiplier!(
            i - body,
            dofs[i],
            &mut lambdas[i],
            w_k[i],
            w_k1[i],
            a_inv[i],
            k_s[i]
        );
    }
    let (power, next) = (lanes(power), lanes(next));
    link.next_power_s = next;
    power
}

/// The L side's correction with the last multiplier of its substeps (eq. 11): link
/// acceleration and velocity of L (eqs. 20, 21), the velocity jump and displacement drift
/// over the interface with the finer side `s` at the same time. Returns the interface power
/// −Σ λ du of this step; sets the link's next L power and rolls ẇ^L_{k+1} into ẇ^L_k.
fn correct_coarse(l: &mut Sub, s: &Sub, link: &mut Link) -> f64 {
    if l.domain.advance().is_some() {
        return correct_coarse_owned(l, s, link);
    }
    let hl = l.state.dt * l.gamma;
    let st = &mut l.state;
    let (step, hdt) = (st.dt, 0.5 * st.dt * st.dt);
    let (v, a, du, ul) = (&mut st.v[..], &mut st.a[..], &st.du[..], &st.u[..]);
    let (vs, us) = (&s.state.v[..], &s.state.u[..]);
    let (mut power, mut next) = (0.0, 0.0);
    let (mut jump, mut drift) = (0.0f64, 0.0f64);
    let multipliers = link
        .dof_l
        .iter()
        .zip(&link.dof_s)
        .zip(link.lambda_s.iter().zip(&mut link.lambda_l))
        .zip(&link.k_l);
    for (((&d, &ds), (&lambda, lambda_l)), &k_l) in multipliers {
        *lambda_l = lambda;
        let q = -lambda * k_l;
        a[d] += q;
        v[d] += hl * q;
        // Interface power of the force −λ on L, over this step and the next.
        power += lambda * du[d];
        next += lambda * (step * v[d] + hdt * a[d]);
        jump = jump.max((v[d] - vs[ds]).abs());
        drift = drift.max((ul[d] - us[ds]).abs());
    }
    for &(is, il) in &link.pinned {
        jump = jump.max((v[il] - vs[is]).abs());
        drift = drift.max((ul[il] - us[is]).abs());
    }
    link.next_power_l = -next;
    std::mem::swap(&mut link.w_l_k, &mut link.w_l_k1);
    link.max_jump = link.max_jump.max(jump);
    link.max_drift = link.max_drift.max(drift);
    -power
}

/// One step of level k = `levels.len() − 1` from `t` to `t_new` (see the crate docs: its
/// free state, then the substeps of the finer levels and its L-side correction, then, as
/// substep `sub = (j, m)` of the next coarser level, its S-side correction). `links` are the
/// interfaces of `levels` and, last when `sub` is given, the one to the next coarser level.
fn step_level(
    levels: &mut [Sub],
    links: &mut [Link],
    t: f64,
    t_new: f64,
    sub: Option<(usize, usize)>,
    damping: f64,
) {
    let k = levels.len() - 1;
    let (finer, cur) = levels.split_at_mut(k);
    let cur = &mut cur[0];
    let (below, above) = links.split_at_mut(k);
    let link_below = below.last_mut();
    let power0 = both(
        link_below.as_ref().map(|l| l.next_power_l),
        sub.map(|_| above[0].next_power_s),
    );
    predict(
        &cur.domain,
        &mut cur.state,
        cur.gamma,
        t_new,
        damping,
        power0,
    );
    explicit::evaluate(&mut cur.domain, &mut cur.state, t_new);
    free(&cur.domain, &mut cur.state, cur.gamma, t_new, damping);
    let mut coarse_power = None;
    if let Some(link) = link_below {
        // Keep ẇ^k_{n+1} on the interface k−1|k; then the finer level's m substeps.
        let v = &cur.state.v[..];
        for (w, &d) in link.w_l_k1.iter_mut().zip(&link.dof_l) {
            *w = v[d];
        }
        // Owner-computes: the owners share their ẇ^L_{k+1} (every rank then holds every
        // multiplier's, as one process does).
        ldpm_engine::dist::share_owned(&cur.domain, &link.dof_l, &mut link.w_l_k1);
        let m = link.m;
        let dt_f = finer[k - 1].state.dt;
        for j in 0..m {
            let (tj0, tj) = (t + j as f64 * dt_f, t + (j + 1) as f64 * dt_f);
            step_level(finer, below, tj0, tj, Some((j, m)), damping);
        }
        let clock = std::time::Instant::now();
        coarse_power = Some(correct_coarse(cur, &finer[k - 1], &mut below[k - 1]));
        below[k - 1].seconds += clock.elapsed().as_secs_f64();
    }
    let fine_power = sub.map(|(j, m)| {
        let clock = std::time::Instant::now();
        let p = correct_fine(cur, &mut above[0], j, m);
        above[0].seconds += clock.elapsed().as_secs_f64();
        p
    });
    let power = both(coarse_power, fine_power);
    finish(&cur.domain, &mut cur.state, damping, power);
}

const COLUMNS: [&str; 3] = ["interface_energy", "velocity_jump", "displacement_drift"];

impl Stepper for GravouilCombescureStepper {
    fn macro_step(&self) -> f64 {
        *self.multiples.last().expect("one level at least") as f64 * self.spec.dt
    }

    fn advance(&mut self, t: f64) {
        let t_new = t + self.macro_step();
        step_level(
            &mut self.levels,
            &mut self.links,
            t,
            t_new,
            None,
            self.spec.damping,
        );
    }

    fn each_domain_mut(&mut self, f: &mut dyn FnMut(&mut ldpm_engine::model::Domain)) {
        for l in &mut self.levels {
            f(&mut l.domain);
        }
    }
    /// The explicit stages on every level, the links by the owners of their particles.
    fn owner_computes(&self) -> bool {
        true
    }
    /// Every level's state; before a row, also the interface DOFs (the interface columns
    /// read them).
    fn gather_state(&mut self, what: Gather<'_>) {
        // Nothing to gather outside an owner-computes run (and nothing allocated: the run
        // loop calls this on every recorded step).
        if self.levels.iter().all(|l| l.domain.advance().is_none()) {
            return;
        }
        let n = self.levels.len();
        let mut interface: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (k, link) in self.links.iter().enumerate() {
            for &(is, il) in &link.all {
                interface[k].push(is as u32);
                interface[k + 1].push(il as u32);
            }
        }
        for (k, l) in self.levels.iter_mut().enumerate() {
            match what.of_part(k) {
                (Some(only), to_root) => {
                    let mut dofs: Vec<u32> = only.iter().chain(&interface[k]).copied().collect();
                    dofs.sort_unstable();
                    dofs.dedup();
                    l.domain.gather_state(&mut l.state, Some(&dofs), to_root);
                }
                (None, to_root) => l.domain.gather_state(&mut l.state, None, to_root),
            }
        }
    }
    fn parts(&self) -> Parts<'_> {
        let n = self.levels.len();
        let mut parts = Parts::new();
        for (k, l) in self.levels.iter().enumerate() {
            let name = match (n, k) {
                (1, _) => "L",
                (2, 0) => "S",
                (2, _) => "L",
                _ => NAMES[k],
            };
            parts.push(Part {
                name,
                level: k,
                domain: &l.domain,
                state: &l.state,
            });
        }
        parts
    }

    fn step_uses(&self) -> Vec<StepUse> {
        self.levels
            .iter()
            .enumerate()
            .map(|(k, l)| StepUse {
                part: k,
                dt: l.state.dt * (2.0 * l.gamma).sqrt(),
            })
            .collect()
    }

    fn columns(&self) -> &'static [&'static str] {
        if self.links.is_empty() {
            &[]
        } else {
            &COLUMNS
        }
    }

    fn record(&self, row: &mut Vec<f64>) {
        if let Some(i) = self.interface() {
            row.extend([i.interface_energy, i.velocity_jump, i.displacement_drift]);
        }
    }

    fn stage_seconds(&self) -> Vec<(&'static str, f64)> {
        if self.links.is_empty() {
            return Vec::new();
        }
        vec![("interface", self.links.iter().map(|l| l.seconds).sum())]
    }

    fn report(&self) -> Vec<(&'static str, f64)> {
        match self.interface() {
            Some(i) => {
                let (jump, drift) = self.interface_extremes();
                vec![
                    ("interface_energy", i.interface_energy),
                    ("velocity_jump_max", jump),
                    ("displacement_drift_max", drift),
                    ("multipliers", self.multiplier_count().0 as f64),
                ]
            }
            None => Vec::new(),
        }
    }

    /// Every level's part, then per interface the free velocities of its L side at both ends
    /// of the coarse step (ẇ^L_k, ẇ^L_{k+1}), the last multipliers of each side, the interface
    /// powers of the next predictors and the running extremes.
    fn save(&self, w: &mut checkpoint::Writer) -> Result<(), checkpoint::CheckpointError> {
        w.u64(self.levels.len() as u64);
        for l in &self.levels {
            checkpoint::save_part(w, &l.domain, &l.state);
        }
        w.u64(self.links.len() as u64);
        for link in &self.links {
            for v in [&link.w_l_k, &link.w_l_k1, &link.lambda_s, &link.lambda_l] {
                w.f64s(v);
            }
            for x in [
                link.next_power_s,
                link.next_power_l,
                link.max_jump,
                link.max_drift,
            ] {
                w.f64(x);
            }
        }
        Ok(())
    }
    fn restore(
        &mut self,
        r: &mut checkpoint::Reader<'_>,
    ) -> Result<(), checkpoint::CheckpointError> {
        let mismatch = |what: &str, saved: u64, here: usize| {
            checkpoint::CheckpointError::Mismatch(format!(
                "GravouilCombescure: {saved} {what} saved, {here} here"
            ))
        };
        let n = r.u64("levels")?;
        if n != self.levels.len() as u64 {
            return Err(mismatch("levels", n, self.levels.len()));
        }
        for l in &mut self.levels {
            checkpoint::restore_part(r, &mut l.domain, &mut l.state)?;
        }
        let n = r.u64("interfaces")?;
        if n != self.links.len() as u64 {
            return Err(mismatch("interfaces", n, self.links.len()));
        }
        for link in &mut self.links {
            r.f64s_into("free velocities of L", &mut link.w_l_k)?;
            r.f64s_into("free velocities of L", &mut link.w_l_k1)?;
            r.f64s_into("multipliers of S", &mut link.lambda_s)?;
            r.f64s_into("multipliers of L", &mut link.lambda_l)?;
            link.next_power_s = r.f64("interface power")?;
            link.next_power_l = r.f64("interface power")?;
            link.max_jump = r.f64("velocity jump")?;
            link.max_drift = r.f64("displacement drift")?;
        }
        Ok(())
    }

    fn describe(&self) -> Vec<String> {
        let me = &self.spec;
        let b = &self.built;
        let n = self.levels.len();
        let big = self.macro_step();
        if n <= 2 {
            return self.describe_two();
        }
        let ratios: Vec<usize> = self.links.iter().map(|l| l.m).collect();
        let mut out = vec![format!(
            "GravouilCombescure: {n} levels by nested subcycling, dt = {:.4e} s (level 0), ratios {:?} ({}), coarsest step {:.4e} s; gamma_S = {}, gamma_L = {}, damping {} 1/s",
            me.dt, ratios, b.ratio_source, big, me.gamma_s, me.gamma_l, me.damping
        )];
        for (k, l) in self.levels.iter().enumerate() {
            let g = stability::gershgorin(&l.domain);
            out.push(format!(
                "  level {k} ({}, plan level {}): {} facets, {} particles, step {:.4e} s = {} dt, stable step {:.4e} s ({:.3} of it, particle {}){}",
                NAMES[k],
                b.plan_level[k],
                l.domain.facets.len(),
                l.domain.n_particles(),
                l.state.dt,
                self.multiples[k],
                g.dt,
                l.state.dt * (2.0 * l.gamma).sqrt() / g.dt,
                g.particle,
                if k == n - 1 && b.untouched > 0 {
                    format!(", {} touched by no facet", b.untouched)
                } else {
                    String::new()
                }
            ));
        }
        for (k, link) in self.links.iter().enumerate() {
            out.push(format!(
                "  interface {k}|{}: {} particles, {} multipliers, {} DOFs prescribed on both copies; mass split {:?}: share of level-{k} copies min {:.3}, max {:.3}, mean {:.3}",
                k + 1,
                link.particles,
                link.dof_s.len(),
                link.pinned.len(),
                me.mass_split,
                link.share_s.0,
                link.share_s.1,
                link.share_s.2
            ));
        }
        out
    }
}

impl GravouilCombescureStepper {
    /// `describe` with one or two levels.
    fn describe_two(&self) -> Vec<String> {
        let (r, me) = (self, &self.spec);
        let b = &r.built;
        let m = self.ratio_in_use();
        let big = self.macro_step();
        let mut out = vec![format!(
            "GravouilCombescure: dt = {:.4e} s (S), m = {} ({}), m dt = {:.4e} s (L); gamma_S = {}, gamma_L = {}, damping {} 1/s",
            me.dt, m, b.ratio_source, big, me.gamma_s, me.gamma_l, me.damping
        )];
        let l = r.levels.last().expect("one level at least");
        let gl = stability::gershgorin(&l.domain);
        if r.levels.len() == 1 {
            out.push(format!(
                "  one subdomain L ({} facets, {} particles, {} touched by no facet): central difference with m dt; stable step {:.4e} s",
                l.domain.facets.len(),
                l.domain.n_particles(),
                b.untouched,
                gl.dt
            ));
            return out;
        }
        let s = &r.levels[0];
        let link = &r.links[0];
        let gs = stability::gershgorin(&s.domain);
        out.push(format!(
            "  S: {} facets, {} particles; L: {} facets, {} particles ({} touched by no facet)",
            s.domain.facets.len(),
            s.domain.n_particles(),
            l.domain.facets.len(),
            l.domain.n_particles(),
            b.untouched
        ));
        out.push(format!(
            "  interface: {} particles with a copy on each side, {} multipliers, {} interface DOFs prescribed on both copies (not in the multiplier system)",
            link.particles,
            link.dof_s.len(),
            link.pinned.len()
        ));
        out.push(format!(
            "  mass split {:?}: share of S copies min {:.3}, max {:.3}, mean {:.3}",
            me.mass_split, link.share_s.0, link.share_s.1, link.share_s.2
        ));
        out.push(format!(
            "  stable steps (Gershgorin): S {:.4e} s (dt = {:.3} of it, particle {}), L {:.4e} s (m dt = {:.3} of it, particle {}); ratio of stable steps {:.2}",
            gs.dt,
            me.dt / gs.dt,
            gs.particle,
            gl.dt,
            big / gl.dt,
            gl.particle,
            gl.dt / gs.dt
        ));
        out
    }
}

ldpm_engine::register_integrator!("GravouilCombescure", GravouilCombescure);
