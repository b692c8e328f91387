//! Integrator "PrakashHjelmstad": two-level explicit subcycling whose interface neither
//! creates nor dissipates energy, in the family of Prakash & Hjelmstad (IJNME 61, 2004): a
//! FETI-style interface problem solved *exactly* once per coarse step, with the response of
//! the fine side through all its substeps — its stiffness included — in the interface
//! operator.
//!
//! # Setting
//!
//! As for `GravouilCombescure` (DESIGN §6): the splitter's level 0 is the fine subdomain S
//! (central difference with Δt = h), level 1 the coarse subdomain L (central difference with
//! H = mh); a particle touched by facets of both sides has one copy in each, with the
//! *balanced* mass split of GC (share ∝ Gershgorin row × bulk stable step² of each side). On
//! every free interface DOF i a multiplier acts as +λ_i on the S copy and −λ_i on the L copy.
//! Both sides run plain central difference (γ = ½, β = 0); interface DOFs prescribed on both
//! copies carry no multiplier. Damping is not supported (c = 0).
//!
//! # The scheme (default, `multiplier: Constant`)
//!
//! Coarse step t_n → t_{n+1}, multiplier Λ_n known from the previous step:
//! 1. L: predictor, forces at t_{n+1}, free velocity Ṽ_{n+1} = V_n + ½H(A_n + Ã_{n+1}).
//! 2. S, *free pass*: the m fine substeps with no multiplier in the window (the force at the
//!    window's first instant t_n is Λ_n, already in a^S at t_n), giving the free mean fine
//!    velocity c⁰ = (1/m) Σ_{j=1..m} v^S_{n,j}; the state of S is then restored (material
//!    history included).
//! 3. The interface problem, exact for a linear S:
//!    (F + D) Λ_{n+1} = Ṽ_{n+1} − c⁰, with D = diag(H / (2 m_L,i)) the L side's link and F the
//!    *fine flexibility*: F_ik = ∂c_i/∂Λ_k, the mean velocity at DOF i of the response of S
//!    (from rest, through the m substeps, with S's stiffness) to a unit force Λ_k held over
//!    the window. F is computed once at set-up by superposition — one run of m substeps per
//!    multiplier on a scratch copy of S, each from its material state as built — and F + D is
//!    LU-factorised once; each coarse step then costs one dense solve, O(n_λ²). In a
//!    distributed run the ranks compute the columns k ≡ rank (mod ranks) and all-gather them
//!    (`Stepper::share_setup`): the same F.
//! 4. S, *real pass*: the m substeps again with force +Λ_{n+1} on every substep instant
//!    t_{n,j}, j = 1..m (link a^S += Λ/m_S, v^S += ½h Λ/m_S). The residual
//!    R = c(Λ) + DΛ − Ṽ is then checked; on a linear S it is round-off. When it exceeds
//!    `tolerance` × the interface velocity scale (softening or damaging S facets), S is
//!    restored and the pass repeated, at most `iterations` times per coarse step, with the
//!    chord correction g = −(F + D)⁻¹R *Anderson-accelerated* (type II, memory 10): with the
//!    differences ΔΛ_i, Δg_i of earlier iterates, γ = argmin ‖g − Σγ_iΔg_i‖₂ and
//!    Λ ← Λ + g − Σγ_i(ΔΛ_i + Δg_i) (on a linear residual: GMRES preconditioned with F + D).
//!    The free pass of step 2 is the residual at Λ = 0, so the solve of step 3 is the first
//!    chord step, and it too is corrected with the differences kept from earlier coarse steps
//!    (the secant information on a cracked S persists). On a linear S no iteration is ever
//!    made and the memory stays empty: the scheme is unchanged there, bit for bit.
//!
//!    Why not the plain chord iteration Λ ← Λ + g: it converges only while the S copies'
//!    response to Λ stays within a factor 2 of the elastic F + D. At a crack next to an
//!    interface particle the S copy's response grows from the elastic F (far below that of
//!    a free mass when ω_S·mΔt ≫ 1) to nearly the free mass's H/(2 m_S), i.e. up to
//!    1 + m_L/m_S times F + D — and the balanced split gives fine S copies small shares
//!    (dog-bone m = 10: mean 0.115, min 0.001). The chord iteration then stalls and diverges:
//!    that was the NaN of `scenarios/dogbone-m10.ron` (step 226 Linear, 260 `iterations: 2`)
//!    and of the regression chain in `tests/cracking.rs`.
//!
//!    **Limit** (documented, not refused: it depends on the cracking, not on the set-up): the
//!    invariant holds only to the work of the residual left, so with too few `iterations`
//!    for a brittle crack at the interface the interface can put energy in (the chain of
//!    `tests/cracking.rs` with `iterations: 2` completes with kinetic energy 2.8 × W_ext). Keep
//!    the default `iterations: 10` on cracking lattices and watch `constraint_residual_max`.
//! 5. L: link with −Λ_{n+1}: A += −Λ/m_L, V += −½H Λ/m_L.
//!
//! What holds at each coarse step: the *mean* fine velocity over the window equals the coarse
//! velocity at its end, (1/m) Σ_{j=1..m} v^S_{n,j} = V_{n+1}, on every multiplier DOF (to
//! round-off on linear S; the residual is reported otherwise). With m = 1 this is velocity
//! continuity at every step, and the scheme is central difference on the whole model to
//! round-off.
//!
//! # The conserved invariant, and why
//!
//! Central difference obeys, for *any* force history g on a DOF, the exact kinematic
//! identity E*_{k+1} − E*_k = ½(g_k + g_{k+1})·(u_{k+1} − u_k), E* = ½vᵀMv − (Δt²/8)aᵀMa
//! (the shadow kinetic energy; for a linear elastic side add ½uᵀKu, the trapezoidal internal
//! work). Summed by parts over a window of m steps (½(Δu_{j−1} + Δu_j) = h v_j):
//!   Σ_j ½(g_j + g_{j+1}) Δu_j = h[½g_0v_0 + Σ_{j=1}^{m−1} g_jv_j + ½g_mv_m] + (h²/4)(g_0a_0 − g_ma_m).
//! With g^S = (Λ_n, Λ_{n+1}, …, Λ_{n+1}) on S, g^L = (−Λ_n, −Λ_{n+1}) on L and the mean-velocity
//! constraint, the interface work of the coarse step is exactly the increment of
//!   C = ½ H Λ·V^L − ½ h Λ·v^S − (h²/4) Λ·a^S + (H²/4) Λ·A^L
//! (all at the coarse instant, on the multiplier DOFs). So
//!   I = Σ_sides (E* + W_int − W_ext) − C
//! is constant: on a linear elastic lattice with no loads, the scheme's discrete energy
//! E*_S + ½u_SᵀK_Su_S + E*_L + ½u_LᵀK_Lu_L − C never changes (to round-off, tested over 10⁵
//! coarse steps). The interface *stores* the bounded amount C (it oscillates, O(H) relative
//! at the interface) and gives it back; it never dissipates it, unlike GC, whose interface
//! work is a net loss. The identity uses only the central-difference kinematics and the
//! constraint, not linearity: with nonlinear or damaging S facets the invariant still holds
//! to the work of the constraint residual, H Λ_{n+1}·r, where r is the residual of the mean
//! velocity constraint left by the flexibility F computed on the initial (elastic) S after
//! the iterations of step 4. That residual is reported (`constraint_residual_max`).
//!
//! # Why not the literal "end-velocity continuity with a linearly interpolated multiplier"
//!
//! Prakash & Hjelmstad interpolate the fine multiplier linearly between Λ_n and Λ_{n+1} and
//! impose v^S = V^L at the coarse instants. With central difference the interface work of a
//! run is then Σ_n H Λ_n·(ṽ_n − V_n), ṽ_n the hat-weighted mean fine velocity over the two
//! windows around t_n: it vanishes only if ṽ_n = V_n, which needs the fine velocities of the
//! *next* window — not a causal condition — and a least-squares search found no local
//! interface term that makes it telescope. That scheme (`multiplier: Linear`, also exact
//! solve with the fine stiffness) is kept for comparison: it shows no secular energy drift
//! over 4·10⁵ coarse steps (measured on a spring chain), but its energy fluctuates by
//! 10⁻²–10⁻³ at m = 5–10 and has no exact invariant. In the causal family where the
//! multiplier Λ_{n+1} acts only in the window it closes, the mean-velocity constraint is the
//! one whose conjugate is a force held over the whole window (the other extreme, an impulse
//! at t_{n+1} with pointwise velocity continuity, kicks the fine side once per window).
//!
//! # Measured against GC
//!
//! `scenarios/bimaterial-bar.ron` (velocity-driven tension wave through the material
//! interface, W_ext = 1.233 J), fine step 2e-7 s, reference central difference at 2e-8 s:
//! `ldpm compare scenarios/bimaterial-bar.ron --threads 1 --reference 'CentralDifference(dt:
//! 2e-8)' --sweep 'PrakashHjelmstad(dt: 2e-7, ratio: [1, 2, 5, 10, 20])' --sweep
//! 'PrakashHjelmstad(dt: 2e-7, multiplier: Linear, ratio: [1, 2, 5, 10, 20])' --sweep
//! 'GravouilCombescure(dt: 2e-7, ratio: [1, 2, 5, 10, 20])' --json runs.json`. "error" is
//! compare's relative L2 error of the monitors, "field" its final-field error, "interface" the
//! reported `interface_energy` / W_ext at t = 8e-4 s (> 0: taken from the mechanical energy;
//! for the Constant form it is the bounded term C, held and given back, not dissipated).
//!
//! | m | GC error | GC field | GC interface | PH error | PH field | PH interface | PH-Linear error | PH-Linear field | PH-Linear interface |
//! |---|---|---|---|---|---|---|---|---|---|
//! | 1 | 1.282e-3 | 1.83e-6 | 0 | 1.282e-3 | 1.83e-6 | 2e-16 | 1.282e-3 | 1.83e-6 | 2e-16 |
//! | 2 | 1.261e-3 | 2.58e-6 | +8.4e-6 | 1.283e-3 | 9.02e-5 | +3.3e-5 | 1.283e-3 | 2.50e-6 | −5.4e-7 |
//! | 5 | 1.494e-3 | 1.06e-5 | +1.9e-5 | 2.920e-3 | 3.60e-4 | +1.3e-4 | 1.493e-3 | 1.05e-5 | −4.3e-6 |
//! | 10 | 4.981e-3 | 3.80e-5 | +2.2e-5 | 7.194e-3 | 8.09e-4 | +3.0e-4 | 4.997e-3 | 3.80e-5 | −1.5e-5 |
//! | 20 | 9.338e-3 | 1.32e-4 | −4.3e-5 | 1.395e-2 | 1.70e-3 | +6.2e-4 | 9.363e-3 | 1.34e-4 | −7.5e-5 |
//!
//! The price of exactness: the Constant form imposes continuity on the window *mean* of the
//! fine velocity, lagging the coarse end velocity by about H/2: its monitor error is up to 2x
//! GC's, its final-field error 13–35x GC's, and the interface holds an O(H) amount of energy
//! while a wave crosses it. The Linear form (literal PH) is as accurate as GC to 1 % and its interface
//! work has no definite sign (no net loss), but it has no exact invariant.
//!
//! The dog-bone (`scenarios/dogbone.ron` with dt = 1e-7 s, m = 4; 2232 multipliers; release
//! build, one run each, load average 4–8 on 2 cores): GC 21.6 s wall, peak F_top 1.02977e4 N,
//! interface loss 1.01e-5 J; PH (defaults) 513 s wall (set-up of F + D 25 s of it), peak F_top
//! 1.02974e4 N, interface holds 8.7e-5 J, invariant drift 1.3e-10 J, 8173 chord iterations
//! (at most 10 per step, from the onset of cracking at ~1.3e-4 s); PH with `iterations: 2,
//! tolerance: 1e-6` 151 s, peak 1.02975e4 N, invariant drift 1.7e-4 J (0.1 % of W_ext). With
//! no iterations it diverged after cracking began. On cracking lattices the exact interface
//! is expensive: each chord iteration costs one more pass of the fine substeps. (Those
//! figures are of the plain chord iteration, before the acceleration of step 4.)
//!
//! `scenarios/dogbone-m10.ron` (m = 10, L at 0.899 of its bound; 546 multipliers, S copies'
//! mean mass share 0.115), with the accelerated iteration, release build, `--threads 1`,
//! `nice -n 19` on a loaded machine: `multiplier: Linear` completes in 471 s wall (3002
//! iterations, 19 of 470 coarse steps left with a residual above 1e-3 m/s at crack events),
//! peak F_top 1.00082e4 N, final 1.5814e3 N, interface energy 2.07e-5 J; `iterations: 2,
//! tolerance: 1e-6` completes in 202 s, peak 1.00084e4 N, final 1.5816e3 N, interface
//! energy −1.44e-4 J (held, C − C0 = 1.48e-4 J), invariant drift 4.1e-6 J. GC: peak 1.0007e4 N;
//! central difference at 2.5e-8 s: 1.0008e4 N. With the plain chord iteration both diverged
//! (NaN at steps 226 and 260).
//!
//! # Levels
//!
//! Two levels only (the exact interface operator couples the fine side's substeps to one
//! coarse side); a plan with more is refused with `BuildError::Levels`. One level: central
//! difference with mΔt.

// The per-DOF loops index several structure-of-arrays vectors at once.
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

/// How the fine side sees the multiplier over a coarse step, and what continuity is imposed.
#[derive(Clone, Copy, Debug, Default, serde::Deserialize, PartialEq, Eq)]
pub enum Multiplier {
    /// Λ_{n+1} held over the fine substeps of the window; the mean fine velocity over the
    /// window equals the coarse velocity at its end. Exactly energy-conserving (see the crate
    /// docs).
    #[default]
    Constant,
    /// Λ linear in time from Λ_n to Λ_{n+1} over the window; the fine velocity at the end of
    /// the window equals the coarse one (Prakash & Hjelmstad's interpolation). No exact
    /// invariant with central difference.
    Linear,
}

ldpm_engine::plugin_params! {
    /// Energy-conserving two-level subcycling (Prakash–Hjelmstad family): the parameters.
    /// [`IntegratorSpec::build`] builds the running integrator.
    #[summary = "two-level explicit subcycling with an interface that neither creates nor dissipates energy (Prakash-Hjelmstad family, exact interface solve with the fine stiffness)"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct PrakashHjelmstad {
        /// fine step of subdomain S
        pub dt: f64, unit "s";
        /// integer step ratio m >= 1: L advances with m dt
        pub ratio: Option<usize>, unit "-", optional "the splitter's suggested ratio";
        /// fine-side multiplier over a coarse step: Constant (exactly conservative) or Linear
        /// (Prakash-Hjelmstad interpolation, end-velocity continuity)
        pub multiplier: Multiplier = Constant, unit "-";
        /// at most this many chord iterations per coarse step when the constraint residual
        /// exceeds `tolerance` (nonlinear fine side); each costs one more pass of the fine
        /// substeps
        pub iterations: usize = 10, unit "-";
        /// constraint residual allowed, relative to the interface velocity scale
        pub tolerance: f64 = 1e-9, unit "-";
    }
}

impl PrakashHjelmstad {
    /// The default (exactly conservative) scheme with fine step `dt` [s] and ratio `ratio`
    /// (None: the splitter's).
    pub fn new(dt: f64, ratio: Option<usize>) -> Self {
        PrakashHjelmstad {
            dt,
            ratio,
            multiplier: Multiplier::Constant,
            iterations: 10,
            tolerance: 1e-9,
        }
    }

    /// Ranges: Δt > 0 finite, m ≥ 1.
    fn check(&self) -> Result<(), String> {
        if !(self.dt > 0.0 && self.dt.is_finite()) {
            return Err(format!("dt must be > 0 s, got {}", self.dt));
        }
        if self.ratio == Some(0) {
            return Err("ratio must be an integer >= 1, got 0".into());
        }
        if !(self.tolerance > 0.0 && self.tolerance.is_finite()) {
            return Err(format!("tolerance must be > 0, got {}", self.tolerance));
        }
        Ok(())
    }
}

/// Interface diagnostics of a two-level run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InterfaceReport {
    /// −(work of the multipliers on both sides) [J]: > 0 is energy lost at the interface.
    pub interface_energy: f64,
    /// Energy held by the interface now, C_n − C_0 [J] (see the crate docs).
    pub interface_stored: f64,
    /// Drift of the invariant, I_n − I_0 = W_iface − (C_n − C_0) [J] (W_iface summed with
    /// compensation): zero to round-off on a linear S.
    pub invariant_drift: f64,
    /// Largest |mean fine velocity − coarse velocity| (Constant) or |v_S − v_L| (Linear) at
    /// the last coarse step [m/s].
    pub constraint_residual: f64,
    /// Largest velocity jump |v_L − v_S| at the interface now [m/s].
    pub velocity_jump: f64,
    /// Largest displacement drift |u_L − u_S| at the interface now [m].
    pub displacement_drift: f64,
}

/// One subdomain with its state.
struct Sub {
    domain: Domain,
    state: State,
}

/// The interface: multipliers, the factorised interface operator and the ledger terms.
struct Link {
    /// DOF in S of each multiplier.
    dof_s: Vec<usize>,
    /// DOF in L of each multiplier.
    dof_l: Vec<usize>,
    /// 1 / m_S of each multiplier DOF.
    inv_ms: Vec<f64>,
    /// 1 / m_L of each multiplier DOF.
    inv_ml: Vec<f64>,
    /// Λ_n: the multiplier at the start of the coarse step.
    lam_n: Vec<f64>,
    /// Λ_{n+1}: the multiplier being applied (zero in the free pass).
    lam_new: Vec<f64>,
    /// The multiplier of the last fine instant (force on S now).
    lam_s: Vec<f64>,
    /// LU factors of F + D.
    lu: Option<nalgebra::linalg::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    /// F + D itself (for one step of iterative refinement of each solve).
    op: nalgebra::DMatrix<f64>,
    /// Scratch: the right-hand side kept for the refinement.
    rhs0: nalgebra::DVector<f64>,
    /// Scratch: the constrained fine quantity being accumulated.
    acc: Vec<f64>,
    /// Scratch: right-hand side.
    rhs: nalgebra::DVector<f64>,
    /// Free velocity of L at the multiplier DOFs, Ṽ_{n+1}.
    w_l: Vec<f64>,
    /// Every interface DOF: (S DOF, L DOF).
    all: Vec<(usize, usize)>,
    /// Interface DOFs prescribed on both copies.
    pinned: Vec<(usize, usize)>,
    /// Σ λ du of the next S predictor (force +λ).
    next_power_s: f64,
    /// −Σ Λ dU of the next L predictor.
    next_power_l: f64,
    /// C at t = 0 [J].
    c0: f64,
    /// C now [J].
    c_now: f64,
    /// Largest |invariant drift| at a coarse step so far [J].
    max_invariant_drift: f64,
    /// Constraint residual of the last coarse step [m/s].
    residual: f64,
    /// Largest constraint residual so far [m/s].
    max_residual: f64,
    /// Largest velocity jump / displacement drift at a coarse step so far.
    max_jump: f64,
    max_drift: f64,
    /// Wall time of computing and factorising F + D [s].
    setup_seconds: f64,
    /// The interface work of both sides, W_iface [J], summed with compensation (the same
    /// increments as the ledger's), for the invariant drift over long runs.
    w_if: Compensated,
    /// Chord iterations (extra S passes) so far, and the most in one coarse step.
    iterations: u64,
    max_iterations: usize,
    /// Owner-computes scratch: this rank's interface power terms of the last pass of S, rows
    /// (j n + i, Λ_i du_i, Λ_i (h v_i + ½h² a_i)) of substep j and its multipliers i.
    terms: Vec<f64>,
}

/// A compensated (Neumaier) running sum.
#[derive(Clone, Copy, Debug, Default)]
struct Compensated {
    sum: f64,
    c: f64,
}

impl Compensated {
    fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.c += (self.sum - t) + x;
        } else {
            self.c += (x - t) + self.sum;
        }
        self.sum = t;
    }
    fn value(&self) -> f64 {
        self.sum + self.c
    }
}

/// A saved copy of the S state and material history (for the free pass).
#[derive(Default)]
struct Snapshot {
    state: State,
    history: Vec<f64>,
    sigma: Vec<[f64; 3]>,
    next_power_s: f64,
}

/// What set-up built, for `describe`.
struct Built {
    m: usize,
    ratio_source: &'static str,
    untouched: usize,
    interface_particles: usize,
    share_s: (f64, f64, f64),
    facets_s: usize,
    facets_l: usize,
}

/// The running integrator.
pub struct PrakashHjelmstadStepper {
    spec: PrakashHjelmstad,
    l: Sub,
    s: Option<Sub>,
    link: Link,
    snap: Snapshot,
    anderson: Anderson,
    built: Built,
    /// The interface operator still to compute (until the first step).
    pending: Option<Pending>,
}

/// A collective of a distributed run's set-up: every rank's values, concatenated in rank
/// order ([`Stepper::share_setup`]).
type AllGather<'a> = dyn FnMut(&[f64]) -> Vec<f64> + 'a;

/// What the interface operator F + D is computed from: a copy of S as built (its material
/// state untouched by any step).
struct Pending {
    scratch: Domain,
}

fn local_of(d: &Domain, p: u32) -> usize {
    d.local_particle(p)
        .expect("interface particle in both domains")
}

fn row_max(rows: &[f64], base: usize, n: usize) -> f64 {
    rows[base..base + n].iter().copied().fold(0.0, f64::max)
}

fn bulk_omega2(d: &Domain, rows: &[f64], skip: &[bool]) -> f64 {
    let n = d.ndof;
    (0..d.n_particles())
        .filter(|&lp| !skip[lp])
        .map(|lp| row_max(rows, lp * n, n))
        .fold(0.0, f64::max)
}

/// Σ λ_i (Δt v + ½Δt² a) over `dofs`: the interface power of the next predictor.
fn next_power(s: &State, dofs: &[usize], lambda: &[f64]) -> f64 {
    let (dt, hdt) = (s.dt, 0.5 * s.dt * s.dt);
    dofs.iter()
        .zip(lambda)
        .map(|(&d, &l)| l * (dt * s.v[d] + hdt * s.a[d]))
        .sum()
}

impl IntegratorSpec for PrakashHjelmstad {
    fn fine_step(&self) -> f64 {
        self.dt
    }

    fn with_fine_step(&self, dt: f64) -> Option<Box<dyn IntegratorSpec>> {
        Some(Box::new(PrakashHjelmstad { dt, ..self.clone() }))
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

impl PrakashHjelmstad {
    /// Build the running integrator on a plan of one level (central difference with mΔt) or
    /// two (level 0 = S with Δt, level 1 = L with mΔt); more levels are refused.
    pub fn stepper(
        &self,
        model: &Model,
        plan: &SplitPlan,
    ) -> Result<PrakashHjelmstadStepper, BuildError> {
        if plan.n_levels > 2 {
            return Err(BuildError::Levels {
                integrator: "PrakashHjelmstad",
                levels: plan.n_levels,
                max: 2,
                hint: "; its exact interface solve couples one fine and one coarse subdomain: give it a splitter with two levels (Region, ByStableStep, ByMaterial)",
            });
        }
        let levels = plan.levels(model)?;
        let empty = ldpm_engine::plan::Level::default();
        let (fine, coarse) = match levels.as_slice() {
            [l] => (&empty, l),
            [s, l] => (s, l),
            _ => unreachable!("a validated plan has 1 or 2 levels here"),
        };
        let suggested = plan.ratios.first().copied().flatten();
        let (m, ratio_source) = match (self.ratio, suggested) {
            (Some(m), _) => (m, "given"),
            (None, Some(m)) => (m, "suggested by the splitter"),
            (None, None) => return Err(BuildError::Invalid(
                "ratio is not given and the splitter suggests none: set ratio: m (an integer >= 1)"
                    .into(),
            )),
        };
        if m == 0 {
            return Err(BuildError::Invalid(
                "ratio must be an integer >= 1, got 0".into(),
            ));
        }
        self.stepper_on(
            model,
            &fine.facets,
            &coarse.facets,
            &fine.interface,
            m,
            ratio_source,
        )
    }

    fn stepper_on(
        &self,
        model: &Model,
        s_facets: &[u32],
        l_facets: &[u32],
        interface: &[u32],
        m: usize,
        ratio_source: &'static str,
    ) -> Result<PrakashHjelmstadStepper, BuildError> {
        let dt = self.dt;
        let np = model.n_particles();
        let mut touched = vec![false; np];
        for k in 0..model.facets.len() {
            touched[model.facets.i[k] as usize] = true;
            touched[model.facets.j[k] as usize] = true;
        }
        let untouched: Vec<u32> = (0..np as u32).filter(|&p| !touched[p as usize]).collect();
        let mut built = Built {
            m,
            ratio_source,
            untouched: untouched.len(),
            interface_particles: interface.len(),
            share_s: (0.0, 0.0, 0.0),
            facets_s: s_facets.len(),
            facets_l: l_facets.len(),
        };
        let empty_link = Link::empty();
        if s_facets.is_empty() {
            let big = m as f64 * dt;
            let mut d = Domain::subset(model, l_facets, &untouched, &|_| 1.0);
            let mut s = State::zeros(d.n_dofs(), big);
            explicit::initialize(&mut d, &mut s, 0.0, 0.0);
            return Ok(PrakashHjelmstadStepper {
                spec: self.clone(),
                l: Sub {
                    domain: d,
                    state: s,
                },
                s: None,
                link: empty_link,
                snap: Snapshot::default(),
                anderson: Anderson::default(),
                built,
                pending: None,
            });
        }
        let big = m as f64 * dt;
        let (share_s, share_l, stats) =
            interface_shares(model, s_facets, l_facets, interface, &untouched, dt, big);
        built.share_s = stats;
        let mut ds = Domain::subset(model, s_facets, &[], &|p| share_s[p as usize]);
        let mut dl = Domain::subset(model, l_facets, &untouched, &|p| share_l[p as usize]);
        let mut m = m;
        if self.ratio.is_none() {
            let bound = stability::gershgorin(&dl).dt;
            let cap = ((0.95 * bound / dt).floor() as usize).max(1);
            if cap < m {
                m = cap;
                built.m = m;
                built.ratio_source = "suggested by the splitter, capped at 0.95 of L's stable step";
            }
        }
        let big = m as f64 * dt;
        let mut ss = State::zeros(ds.n_dofs(), dt);
        let mut sl = State::zeros(dl.n_dofs(), big);
        explicit::initialize(&mut ds, &mut ss, 0.0, 0.0);
        explicit::initialize(&mut dl, &mut sl, 0.0, 0.0);
        let mut link = link_dofs(&ds, &dl, interface, model.ndof());
        // The fine flexibility, on a copy of S as built ([`Pending`]): computed at the end of
        // the build, or, in a distributed run, shared among the ranks (`Stepper::share_setup`).
        let scratch = Domain::subset(model, s_facets, &[], &|p| share_s[p as usize]);
        link.rhs0 = nalgebra::DVector::zeros(link.dof_s.len());
        couple_initial(&mut link, (&ds, &mut ss), (&dl, &mut sl));
        ss.ledger.initial_kinetic = ss.shadow_kinetic(&ds.mass);
        sl.ledger.initial_kinetic = sl.shadow_kinetic(&dl.mass);
        let mut st = PrakashHjelmstadStepper {
            spec: self.clone(),
            l: Sub {
                domain: dl,
                state: sl,
            },
            s: Some(Sub {
                domain: ds,
                state: ss,
            }),
            link,
            snap: Snapshot::default(),
            anderson: Anderson::default(),
            built,
            pending: Some(Pending { scratch }),
        };
        st.link.c0 = st.c_term();
        st.link.c_now = st.link.c0;
        if !ldpm_engine::integrator::shared_setup() {
            st.finish_setup(None);
        }
        Ok(st)
    }
}

/// Shares of each interface particle's mass, inertia and loads for its S and L copies (GC's
/// balanced split: w_side = Gershgorin row of the side / bulk ω² of the side).
fn interface_shares(
    model: &Model,
    s_facets: &[u32],
    l_facets: &[u32],
    interface: &[u32],
    untouched: &[u32],
    dt: f64,
    big: f64,
) -> (Vec<f64>, Vec<f64>, (f64, f64, f64)) {
    let np = model.n_particles();
    let s_full = Domain::subset(model, s_facets, &[], &|_| 1.0);
    let l_full = Domain::subset(model, l_facets, untouched, &|_| 1.0);
    let rows_s = stability::gershgorin_rows(&s_full);
    let rows_l = stability::gershgorin_rows(&l_full);
    let mut is_iface = vec![false; np];
    for &p in interface {
        is_iface[p as usize] = true;
    }
    let skip =
        |d: &Domain| -> Vec<bool> { d.global.iter().map(|&p| is_iface[p as usize]).collect() };
    let w2_of = |w2: f64, step: f64| if w2 > 0.0 { w2 } else { (2.0 / step).powi(2) };
    let w2_s = w2_of(bulk_omega2(&s_full, &rows_s, &skip(&s_full)), dt);
    let w2_l = w2_of(bulk_omega2(&l_full, &rows_l, &skip(&l_full)), big);
    let nd = model.ndof();
    let mut share_s = vec![1.0; np];
    let mut share_l = vec![1.0; np];
    let (mut lo, mut hi, mut sum) = (f64::INFINITY, 0.0f64, 0.0);
    for &p in interface {
        let rs = row_max(&rows_s, local_of(&s_full, p) * nd, nd);
        let rl = row_max(&rows_l, local_of(&l_full, p) * nd, nd);
        let (ws, wl) = (rs / w2_s, rl / w2_l);
        let f = if ws + wl > 0.0 {
            (ws / (ws + wl)).clamp(1e-3, 1.0 - 1e-3)
        } else {
            0.5
        };
        share_s[p as usize] = f;
        share_l[p as usize] = 1.0 - f;
        lo = lo.min(f);
        hi = hi.max(f);
        sum += f;
    }
    let stats = if interface.is_empty() {
        (0.0, 0.0, 0.0)
    } else {
        (lo, hi, sum / interface.len() as f64)
    };
    (share_s, share_l, stats)
}

impl Link {
    fn empty() -> Link {
        Link {
            dof_s: Vec::new(),
            dof_l: Vec::new(),
            inv_ms: Vec::new(),
            inv_ml: Vec::new(),
            lam_n: Vec::new(),
            lam_new: Vec::new(),
            lam_s: Vec::new(),
            lu: None,
            op: nalgebra::DMatrix::zeros(0, 0),
            rhs0: nalgebra::DVector::zeros(0),
            acc: Vec::new(),
            rhs: nalgebra::DVector::zeros(0),
            w_l: Vec::new(),
            all: Vec::new(),
            pinned: Vec::new(),
            next_power_s: 0.0,
            next_power_l: 0.0,
            c0: 0.0,
            c_now: 0.0,
            max_invariant_drift: 0.0,
            residual: 0.0,
            max_residual: 0.0,
            max_jump: 0.0,
            max_drift: 0.0,
            setup_seconds: 0.0,
            w_if: Compensated::default(),
            iterations: 0,
            max_iterations: 0,
            terms: Vec::new(),
        }
    }
}

/// The multiplier DOFs: every interface DOF not prescribed on either copy.
fn link_dofs(ds: &Domain, dl: &Domain, interface: &[u32], nd: usize) -> Link {
    let mut link = Link::empty();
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
            link.dof_s.push(is);
            link.dof_l.push(il);
            link.inv_ms.push(1.0 / ds.mass[is]);
            link.inv_ml.push(1.0 / dl.mass[il]);
        }
    }
    let n = link.dof_s.len();
    link.lam_n = vec![0.0; n];
    link.lam_new = vec![0.0; n];
    link.lam_s = vec![0.0; n];
    link.acc = vec![0.0; n];
    link.w_l = vec![0.0; n];
    link.rhs = nalgebra::DVector::zeros(n);
    link
}

/// Weights of substep j (1..=m): force on S = a_j Λ_n + b_j Λ_{n+1}; the constrained quantity
/// accumulates c_j v_j.
fn weights(kind: Multiplier, j: usize, m: usize) -> (f64, f64, f64) {
    match kind {
        Multiplier::Constant => (0.0, 1.0, 1.0 / m as f64),
        Multiplier::Linear => {
            let b = j as f64 / m as f64;
            (1.0 - b, b, if j == m { 1.0 } else { 0.0 })
        }
    }
}

/// Columns `columns` of the fine flexibility F (column `columns[c]` at `[c n .. (c + 1) n]`):
/// the constrained quantity at
/// every multiplier DOF of S's response from rest, through m substeps of central difference
/// with S's stiffness and its prescribed DOFs held at zero, to a unit multiplier Λ_{n+1} at
/// DOF k (with weights b_j). Computed with a small probe force (so that history-dependent
/// laws stay in their initial elastic range) and scaled back.
fn flexibility(
    d: &mut Domain,
    link: &Link,
    m: usize,
    h: f64,
    kind: Multiplier,
    columns: &[usize],
) -> Vec<f64> {
    let n = link.dof_s.len();
    let nd = d.n_dofs();
    let mut out = vec![0.0; n * columns.len()];
    let (mut u, mut v, mut a, mut f) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
    let pres: Vec<usize> = d.prescribed.iter().map(|p| p.dof).collect();
    let big = m as f64 * h;
    // Every column from the material state as built (the probes stay elastic, but a law may
    // still record them), so a column is the same whichever others a process computes.
    let (history, sigma) = (d.history.clone(), d.sigma.clone());
    for (c, &k) in columns.iter().enumerate() {
        d.history.copy_from_slice(&history);
        d.sigma.copy_from_slice(&sigma);
        let dk = link.dof_s[k];
        // Displacement of order 1e-9 m over the window from a free mass: far below any
        // softening threshold.
        let probe = 1e-9 * d.mass[dk] / (big * big);
        u.fill(0.0);
        v.fill(0.0);
        a.fill(0.0);
        for j in 1..=m {
            let (_, b, w) = weights(kind, j, m);
            for i in 0..nd {
                u[i] += h * v[i] + 0.5 * h * h * a[i];
                v[i] += 0.5 * h * a[i];
            }
            for &p in &pres {
                u[p] = 0.0;
            }
            d.internal_forces(&u, h, &mut f);
            for i in 0..nd {
                a[i] = -f[i] / d.mass[i];
            }
            a[dk] += b * probe / d.mass[dk];
            for &p in &pres {
                a[p] = 0.0;
                v[p] = 0.0;
            }
            for i in 0..nd {
                v[i] += 0.5 * h * a[i];
            }
            if w != 0.0 {
                for i in 0..n {
                    out[c * n + i] += w * v[link.dof_s[i]] / probe;
                }
            }
        }
    }
    out
}

/// The coupling at t = 0 on the accelerations (both copies start with the same acceleration):
/// Λ_0 = (a_L − a_S) / (1/m_L + 1/m_S).
fn couple_initial(
    link: &mut Link,
    (ds, ss): (&Domain, &mut State),
    (dl, sl): (&Domain, &mut State),
) {
    for i in 0..link.dof_s.len() {
        let (is, il) = (link.dof_s[i], link.dof_l[i]);
        let (ms, ml) = (ds.mass[is], dl.mass[il]);
        let lam = (sl.a[il] - ss.a[is]) / (1.0 / ml + 1.0 / ms);
        sl.a[il] -= lam / ml;
        ss.a[is] += lam / ms;
        link.lam_n[i] = lam;
        link.lam_s[i] = lam;
    }
    link.next_power_s = next_power(ss, &link.dof_s, &link.lam_s);
    link.next_power_l = -next_power(sl, &link.dof_l, &link.lam_n);
}

fn copy_state(dst: &mut State, src: &State) {
    for (d, s) in [
        (&mut dst.u, &src.u),
        (&mut dst.v, &src.v),
        (&mut dst.a, &src.a),
        (&mut dst.du, &src.du),
        (&mut dst.f_int, &src.f_int),
        (&mut dst.f_ext, &src.f_ext),
        (&mut dst.reaction, &src.reaction),
    ] {
        d.clear();
        d.extend_from_slice(s);
    }
    dst.ledger = src.ledger;
    dst.dt = src.dt;
}

/// One fine substep j (1..=m) of S to `tj` with force a_j Λ_n + b_j Λ_{n+1} on the
/// multiplier DOFs; accumulates c_j v into `link.acc`.
fn substep(s: &mut Sub, link: &mut Link, tj: f64, j: usize, (aj, bj, cj): (f64, f64, f64)) {
    if s.domain.advance().is_some() {
        substep_owned(s, link, tj, j, (aj, bj, cj));
        return;
    }
    explicit::predict_gamma(&s.domain, &mut s.state, tj, 0.0, 0.5);
    s.state.ledger.interface_work += 0.5 * link.next_power_s;
    link.w_if.add(0.5 * link.next_power_s);
    explicit::evaluate(&mut s.domain, &mut s.state, tj);
    explicit::correct_gamma(&s.domain, &mut s.state, tj, 0.0, 0.5);
    let st = &mut s.state;
    let (h, hh) = (st.dt, 0.5 * st.dt);
    let hdt = 0.5 * h * h;
    let (mut power, mut next) = (0.0, 0.0);
    for i in 0..link.dof_s.len() {
        let d = link.dof_s[i];
        let lam = aj * link.lam_n[i] + bj * link.lam_new[i];
        link.lam_s[i] = lam;
        let q = lam * link.inv_ms[i];
        st.a[d] += q;
        st.v[d] += hh * q;
        power += lam * st.du[d];
        next += lam * (h * st.v[d] + hdt * st.a[d]);
        link.acc[i] += cj * st.v[d];
    }
    link.next_power_s = next;
    st.ledger.interface_work += 0.5 * power;
    link.w_if.add(0.5 * power);
}

/// [`substep`] in an owner-computes run (DESIGN §11): the explicit stages over the particles
/// this rank advances, then the link on the multiplier DOFs it advances (Λ is known on every
/// rank, so the link acceleration and velocity need nothing from the others) and c_j v
/// accumulated there. The interface powers are sums over every multiplier in order: the owners
/// keep their terms in `link.terms` (key (j − 1) n + i), and [`replay_powers`] adds them in
/// the one-process order once the pass that stands is known; until then the ledger's
/// interface work and W_iface are left as the pass found them.
fn substep_owned(s: &mut Sub, link: &mut Link, tj: f64, j: usize, (aj, bj, cj): (f64, f64, f64)) {
    let Sub { domain, state } = s;
    explicit::predict_gamma(domain, state, tj, 0.0, 0.5);
    explicit::evaluate(domain, state, tj);
    explicit::correct_gamma(domain, state, tj, 0.0, 0.5);
    let adv = domain.advance().expect("an owner-computes domain");
    let nd = domain.ndof;
    let n = link.dof_s.len();
    let (h, hh) = (state.dt, 0.5 * state.dt);
    let hdt = 0.5 * h * h;
    for i in 0..n {
        let lam = aj * link.lam_n[i] + bj * link.lam_new[i];
        link.lam_s[i] = lam;
        let d = link.dof_s[i];
        if !adv.advanced.contains(&(d / nd)) {
            continue;
        }
        let q = lam * link.inv_ms[i];
        state.a[d] += q;
        state.v[d] += hh * q;
        link.acc[i] += cj * state.v[d];
        if adv.owned.contains(&(d / nd)) {
            let next = lam * (h * state.v[d] + hdt * state.a[d]);
            link.terms
                .extend([((j - 1) * n + i) as f64, lam * state.du[d], next]);
        }
    }
}

/// Owner-computes, a collective, after the pass of S that stands: its interface work added as
/// one process adds it in [`substep`] (per substep, half the previous substep's next power at
/// the predictor, then half its power, each a sum over the multipliers in order), from every
/// owner's `link.terms`; sets the next S power. Nothing outside an owner-computes run.
fn replay_powers(s: &mut Sub, link: &mut Link, m: usize) {
    let Some((x, _)) = s.domain.owner_computes() else {
        return;
    };
    let n = link.dof_s.len();
    let rows = x.all_gather_rows(&link.terms, 3);
    assert_eq!(
        rows.len(),
        3 * m * n,
        "every multiplier's terms once per substep"
    );
    let mut next = link.next_power_s;
    for j in 0..m {
        s.state.ledger.interface_work += 0.5 * next;
        link.w_if.add(0.5 * next);
        let (mut power, mut nx) = (0.0, 0.0);
        for r in rows[3 * j * n..3 * (j + 1) * n].chunks_exact(3) {
            power += r[1];
            nx += r[2];
        }
        next = nx;
        s.state.ledger.interface_work += 0.5 * power;
        link.w_if.add(0.5 * power);
    }
    link.next_power_s = next;
}

/// Step 5, the L link with −Λ_{n+1} (A += −Λ/m_L, V += −½HΛ/m_L), its interface powers, the
/// constraint residual, the velocity jump and displacement drift over the interface, and C
/// now; `big` is H.
fn link_coarse(l: &mut Sub, s: &Sub, link: &mut Link, big: f64) {
    if l.domain.advance().is_some() {
        link_coarse_owned(l, s, link, big);
        return;
    }
    let n = link.dof_s.len();
    let st = &mut l.state;
    let (hl, hdt) = (0.5 * big, 0.5 * big * big);
    let (mut power, mut next, mut resid) = (0.0, 0.0, 0.0f64);
    for i in 0..n {
        let d = link.dof_l[i];
        let lam = link.lam_new[i];
        let q = -lam * link.inv_ml[i];
        st.a[d] += q;
        st.v[d] += hl * q;
        power += lam * st.du[d];
        next += lam * (big * st.v[d] + hdt * st.a[d]);
        resid = resid.max((link.acc[i] - st.v[d]).abs());
        link.lam_n[i] = lam;
    }
    link.next_power_l = -next;
    st.ledger.interface_work -= 0.5 * power;
    link.w_if.add(-0.5 * power);
    link.residual = resid;
    link.max_residual = link.max_residual.max(resid);
    let (mut jump, mut drift) = (0.0f64, 0.0f64);
    for &(is, il) in &link.all {
        jump = jump.max((st.v[il] - s.state.v[is]).abs());
        drift = drift.max((st.u[il] - s.state.u[is]).abs());
    }
    link.max_jump = link.max_jump.max(jump);
    link.max_drift = link.max_drift.max(drift);
    link.c_now = c_term(link, &s.state, st);
}

/// [`link_coarse`] in an owner-computes run: every rank corrects the L DOFs it advances (Λ is
/// known everywhere); the owner of a multiplier's particle (the same rank on both sides:
/// particles are owned by key ranges) computes its power terms, residual and C term, and of
/// the interface DOFs it owns the jump and drift; all are gathered and added in multiplier
/// order, the extremes as maxima (any order gives the one-process value).
fn link_coarse_owned(l: &mut Sub, s: &Sub, link: &mut Link, big: f64) {
    let Sub { domain, state: st } = l;
    let (x, adv) = domain.owner_computes().expect("an owner-computes domain");
    let adv_s = s.domain.advance().expect("an owner-computes domain");
    let (nd, nd_s) = (domain.ndof, s.domain.ndof);
    let (h, ss) = (s.state.dt, &s.state);
    let n = link.dof_s.len();
    let (hl, hdt) = (0.5 * big, 0.5 * big * big);
    let mut mine = Vec::new();
    for i in 0..n {
        let d = link.dof_l[i];
        let lam = link.lam_new[i];
        link.lam_n[i] = lam;
        if !adv.advanced.contains(&(d / nd)) {
            continue;
        }
        let q = -lam * link.inv_ml[i];
        st.a[d] += q;
        st.v[d] += hl * q;
        if adv.owned.contains(&(d / nd)) {
            let ds = link.dof_s[i];
            assert!(
                adv_s.owned.contains(&(ds / nd_s)),
                "an interface particle has the same owner on both sides"
            );
            let c = lam * (0.5 * big * st.v[d] + 0.25 * big * big * st.a[d])
                - link.lam_s[i] * (0.5 * h * ss.v[ds] + 0.25 * h * h * ss.a[ds]);
            mine.extend([
                i as f64,
                lam * st.du[d],
                lam * (big * st.v[d] + hdt * st.a[d]),
                (link.acc[i] - st.v[d]).abs(),
                c,
            ]);
        }
    }
    let (mut jump, mut drift) = (0.0f64, 0.0f64);
    for &(is, il) in &link.all {
        if adv.owned.contains(&(il / nd)) {
            jump = jump.max((st.v[il] - ss.v[is]).abs());
            drift = drift.max((st.u[il] - ss.u[is]).abs());
        }
    }
    mine.extend([-1.0, jump, drift, 0.0, 0.0]);
    let rows = x.all_gather_rows(&mine, 5);
    let ([jump, drift], rows) = ldpm_engine::dist::rank_maxima(&rows, 5);
    let (mut power, mut next, mut resid, mut c) = (0.0, 0.0, 0.0f64, 0.0);
    for r in rows.chunks_exact(5) {
        power += r[1];
        next += r[2];
        resid = resid.max(r[3]);
        c += r[4];
    }
    assert_eq!(rows.len() / 5, n, "every multiplier once");
    link.next_power_l = -next;
    st.ledger.interface_work -= 0.5 * power;
    link.w_if.add(-0.5 * power);
    link.residual = resid;
    link.max_residual = link.max_residual.max(resid);
    link.max_jump = link.max_jump.max(jump);
    link.max_drift = link.max_drift.max(drift);
    link.c_now = c;
}

/// C = ½HΛ·V_L − ½hΛ·v_S − (h²/4)Λ·a_S + (H²/4)Λ·A_L over the multiplier DOFs of the states
/// `ss` (S, step h) and `sl` (L, step H) [J].
fn c_term(link: &Link, ss: &State, sl: &State) -> f64 {
    let (h, big) = (ss.dt, sl.dt);
    let mut c = 0.0;
    for i in 0..link.dof_s.len() {
        let (ds, dl) = (link.dof_s[i], link.dof_l[i]);
        let (lam, lam_s) = (link.lam_n[i], link.lam_s[i]);
        c += lam * (0.5 * big * sl.v[dl] + 0.25 * big * big * sl.a[dl])
            - lam_s * (0.5 * h * ss.v[ds] + 0.25 * h * h * ss.a[ds]);
    }
    c
}

/// Put S back to the snapshot taken before the free pass (state, material history, tractions,
/// interface power and work).
fn restore(s: &mut Sub, link: &mut Link, snap: &Snapshot, w_if: Compensated) {
    copy_state(&mut s.state, &snap.state);
    s.domain.history.copy_from_slice(&snap.history);
    s.domain.sigma.copy_from_slice(&snap.sigma);
    link.next_power_s = snap.next_power_s;
    link.w_if = w_if;
}

/// g = (F + D)⁻¹ `link.rhs` (with one step of iterative refinement): the chord correction
/// of Λ_{n+1}; zero if the operator is singular.
fn precondition(link: &mut Link) -> nalgebra::DVector<f64> {
    let n = link.lam_new.len();
    let Some(lu) = &link.lu else {
        return nalgebra::DVector::zeros(n);
    };
    link.rhs0.copy_from(&link.rhs);
    if !lu.solve_mut(&mut link.rhs) {
        return nalgebra::DVector::zeros(n);
    }
    link.rhs0.gemv(-1.0, &link.op, &link.rhs, 1.0);
    if lu.solve_mut(&mut link.rhs0) {
        link.rhs += &link.rhs0;
    }
    link.rhs.clone()
}

/// Anderson acceleration (type II, Walker & Ni 2011) of the chord iteration Λ ← Λ + g(Λ),
/// g = −(F + D)⁻¹R: with the differences ΔΛ_i, Δg_i of the previous iterates of this coarse
/// step, γ = argmin ‖g_k − Σ γ_i Δg_i‖₂ and Λ_{k+1} = Λ_k + g_k − Σ γ_i (ΔΛ_i + Δg_i). On a
/// linear residual this is GMRES preconditioned with F + D: it converges where the plain chord
/// iteration stalls or diverges, which it does once facets at interface particles crack and
/// the S copy's response to Λ grows far beyond the elastic F (up to m_L/m_S times).
#[derive(Default)]
struct Anderson {
    /// The previous iterate Λ_{k−1} and its g_{k−1}.
    prev: Option<(nalgebra::DVector<f64>, nalgebra::DVector<f64>)>,
    /// ΔΛ_i and Δg_i, oldest first.
    dx: Vec<nalgebra::DVector<f64>>,
    dg: Vec<nalgebra::DVector<f64>>,
}

impl Anderson {
    /// Columns kept (the iteration count per coarse step is at most `iterations`).
    const MEMORY: usize = 10;

    /// A new coarse step: the previous iterate is of another residual map; the differences
    /// (the secant information on the S response) are kept.
    fn restart(&mut self) {
        self.prev = None;
    }

    /// Replace the iterate `x` = Λ_k, whose correction is `g`, by Λ_{k+1}.
    fn next(&mut self, x: &mut [f64], g: nalgebra::DVector<f64>) {
        let xk = nalgebra::DVector::from_column_slice(x);
        if let Some((xp, gp)) = self.prev.take() {
            if self.dx.len() == Self::MEMORY {
                self.dx.remove(0);
                self.dg.remove(0);
            }
            self.dx.push(&xk - xp);
            self.dg.push(&g - gp);
        }
        let mut step = g.clone();
        if !self.dg.is_empty() {
            let a = nalgebra::DMatrix::from_columns(&self.dg);
            let svd = a.svd(true, true);
            let eps = 1e-12 * svd.singular_values.max();
            if let Ok(gamma) = svd.solve(&g, eps) {
                if gamma.iter().all(|c| c.is_finite()) {
                    for (i, c) in gamma.iter().enumerate() {
                        step.axpy(-c, &self.dx[i], 1.0);
                        step.axpy(-c, &self.dg[i], 1.0);
                    }
                }
            }
        }
        for (xi, d) in x.iter_mut().zip(step.iter()) {
            *xi += d;
        }
        self.prev = Some((xk, g));
    }
}

const COLUMNS: [&str; 5] = [
    "interface_energy",
    "interface_stored",
    "invariant_drift",
    "constraint_residual",
    "velocity_jump",
];

impl PrakashHjelmstadStepper {
    /// Compute the fine flexibility F and factorise F + D, unless done: every column here, or
    /// (`share` = rank, ranks, all-gather of a distributed run) the columns k ≡ rank (mod
    /// ranks) here and the others from the ranks that computed them. A column is the same
    /// bits wherever it is computed ([`flexibility`]), so F is the one process's.
    fn finish_setup(&mut self, share: Option<(usize, usize, &mut AllGather<'_>)>) {
        let Some(mut pending) = self.pending.take() else {
            return;
        };
        let t0 = std::time::Instant::now();
        let (m, dt, kind) = (self.built.m, self.spec.dt, self.spec.multiplier);
        let big = m as f64 * dt;
        let link = &mut self.link;
        let n = link.dof_s.len();
        let scratch = &mut pending.scratch;
        let flex = match share {
            // One all-gather of every column (with its index): at most 2^31 - 1 values.
            Some((rank, ranks, all_gather)) if ranks > 1 && n * (n + 1) <= i32::MAX as usize => {
                let columns: Vec<usize> = (rank..n).step_by(ranks).collect();
                let part = flexibility(scratch, link, m, dt, kind, &columns);
                let mut mine = Vec::with_capacity(columns.len() * (n + 1));
                for (c, &k) in columns.iter().enumerate() {
                    mine.push(k as f64);
                    mine.extend_from_slice(&part[c * n..(c + 1) * n]);
                }
                let all = all_gather(&mine);
                assert_eq!(all.len(), n * (n + 1), "every column of F once");
                let mut flex = vec![0.0; n * n];
                for column in all.chunks_exact(n + 1) {
                    let k = column[0] as usize;
                    flex[k * n..(k + 1) * n].copy_from_slice(&column[1..]);
                }
                flex
            }
            _ => flexibility(scratch, link, m, dt, kind, &(0..n).collect::<Vec<_>>()),
        };
        let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for k in 0..n {
                a[(i, k)] = flex[k * n + i];
            }
            a[(i, i)] += 0.5 * big * link.inv_ml[i];
        }
        link.lu = Some(a.clone().lu());
        link.op = a;
        link.setup_seconds = t0.elapsed().as_secs_f64();
    }

    /// The ratio m in use.
    pub fn ratio_in_use(&self) -> usize {
        self.built.m
    }

    /// Number of multipliers and of interface DOFs prescribed on both copies.
    pub fn multiplier_count(&self) -> (usize, usize) {
        (self.link.dof_s.len(), self.link.pinned.len())
    }

    /// Wall time of computing the fine flexibility and factorising the interface operator [s].
    pub fn setup_seconds(&self) -> f64 {
        self.link.setup_seconds
    }

    /// Largest |invariant drift| [J], constraint residual [m/s], velocity jump [m/s] and
    /// displacement drift [m] seen at the coarse steps so far.
    pub fn extremes(&self) -> (f64, f64, f64, f64) {
        let l = &self.link;
        (
            l.max_invariant_drift,
            l.max_residual,
            l.max_jump,
            l.max_drift,
        )
    }

    /// C = ½HΛ·V_L − ½hΛ·v_S − (h²/4)Λ·a_S + (H²/4)Λ·A_L over the multiplier DOFs now [J].
    fn c_term(&self) -> f64 {
        let Some(s) = &self.s else { return 0.0 };
        c_term(&self.link, &s.state, &self.l.state)
    }

    /// I_n − I_0 = W_iface − (C_n − C_0) [J].
    fn invariant_drift(&self) -> f64 {
        self.link.w_if.value() - (self.link.c_now - self.link.c0)
    }

    /// Interface diagnostics now (None with one subdomain).
    pub fn interface(&self) -> Option<InterfaceReport> {
        let s = self.s.as_ref()?;
        let (mut jump, mut drift) = (0.0f64, 0.0f64);
        for &(is, il) in &self.link.all {
            jump = jump.max((self.l.state.v[il] - s.state.v[is]).abs());
            drift = drift.max((self.l.state.u[il] - s.state.u[is]).abs());
        }
        let w_if = s.state.ledger.interface_work + self.l.state.ledger.interface_work;
        let stored = self.link.c_now - self.link.c0;
        Some(InterfaceReport {
            interface_energy: -w_if,
            interface_stored: stored,
            invariant_drift: self.invariant_drift(),
            constraint_residual: self.link.residual,
            velocity_jump: jump,
            displacement_drift: drift,
        })
    }
}

impl Stepper for PrakashHjelmstadStepper {
    fn macro_step(&self) -> f64 {
        self.built.m as f64 * self.spec.dt
    }

    fn advance(&mut self, t: f64) {
        self.finish_setup(None);
        let (dt, m) = (self.spec.dt, self.built.m);
        let big = m as f64 * dt;
        let t_new = t + big;
        let kind = self.spec.multiplier;
        let PrakashHjelmstadStepper {
            l,
            s,
            link,
            snap,
            anderson,
            ..
        } = self;
        let Some(s) = s.as_mut() else {
            explicit::step(&mut l.domain, &mut l.state, t, 0.0);
            return;
        };
        // 1. L: predictor, forces, free velocity.
        explicit::predict_gamma(&l.domain, &mut l.state, t_new, 0.0, 0.5);
        l.state.ledger.interface_work += 0.5 * link.next_power_l;
        link.w_if.add(0.5 * link.next_power_l);
        explicit::evaluate(&mut l.domain, &mut l.state, t_new);
        explicit::correct_gamma(&l.domain, &mut l.state, t_new, 0.0, 0.5);
        for (w, &d) in link.w_l.iter_mut().zip(&link.dof_l) {
            *w = l.state.v[d];
        }
        ldpm_engine::dist::share_owned(&l.domain, &link.dof_l, &mut link.w_l);
        let n = link.dof_s.len();
        // 2. S free pass (Λ_{n+1} = 0), then restore S.
        copy_state(&mut snap.state, &s.state);
        snap.history.clear();
        snap.history.extend_from_slice(&s.domain.history);
        snap.sigma.clear();
        snap.sigma.extend_from_slice(&s.domain.sigma);
        snap.next_power_s = link.next_power_s;
        let w_if = link.w_if;
        link.lam_new.iter_mut().for_each(|x| *x = 0.0);
        link.acc.iter_mut().for_each(|x| *x = 0.0);
        link.terms.clear();
        for j in 1..=m {
            substep(s, link, t + j as f64 * dt, j, weights(kind, j, m));
        }
        ldpm_engine::dist::share_owned(&s.domain, &link.dof_s, &mut link.acc);
        restore(s, link, snap, w_if);
        // 3. The interface problem (F + D) Λ_{n+1} = Ṽ − c⁰.
        for i in 0..n {
            link.rhs[i] = link.w_l[i] - link.acc[i];
        }
        // The free pass is the residual at Λ_{n+1} = 0, so the elastic solve is the first
        // chord correction; the accelerator's differences kept from earlier coarse steps (the
        // S response of cracked facets persists) correct it before the first real pass.
        link.lam_new.iter_mut().for_each(|x| *x = 0.0);
        let g = precondition(link);
        anderson.restart();
        anderson.next(&mut link.lam_new, g);
        // 4. S real pass; with a nonlinear S, iterations on the residual
        //    R = c(Λ) + DΛ − Ṽ preconditioned with the initial operator, g = −(F + D)⁻¹R,
        //    Anderson-accelerated (the chord step Λ + g corrected by the last differences).
        let (tol, max_iter) = (self.spec.tolerance, self.spec.iterations);
        let mut it = 0;
        loop {
            link.acc.iter_mut().for_each(|x| *x = 0.0);
            link.terms.clear();
            for j in 1..=m {
                substep(s, link, t + j as f64 * dt, j, weights(kind, j, m));
            }
            ldpm_engine::dist::share_owned(&s.domain, &link.dof_s, &mut link.acc);
            let (mut res, mut scale) = (0.0f64, 0.0f64);
            for i in 0..n {
                let v_l = link.w_l[i] - 0.5 * big * link.inv_ml[i] * link.lam_new[i];
                let r = link.acc[i] - v_l;
                link.rhs[i] = -r;
                res = res.max(r.abs());
                scale = scale.max(v_l.abs()).max(link.acc[i].abs());
            }
            if it >= max_iter || res <= tol * scale || !res.is_finite() {
                break;
            }
            it += 1;
            restore(s, link, snap, w_if);
            let g = precondition(link);
            anderson.next(&mut link.lam_new, g);
        }
        replay_powers(s, link, m);
        link.iterations += it as u64;
        link.max_iterations = link.max_iterations.max(it);
        // 5. L link with −Λ_{n+1}.
        link_coarse(l, s, link, big);
        self.link.max_invariant_drift = self
            .link
            .max_invariant_drift
            .max(self.invariant_drift().abs());
    }

    fn each_domain_mut(&mut self, f: &mut dyn FnMut(&mut ldpm_engine::model::Domain)) {
        // Between macro steps no saved copy of S's facet state is pending (the free pass
        // saves and restores it inside a step).
        if let Some(s) = &mut self.s {
            f(&mut s.domain);
        }
        f(&mut self.l.domain);
    }
    /// The fine flexibility's columns split among the ranks, then all-gathered.
    fn share_setup(
        &mut self,
        rank: usize,
        ranks: usize,
        all_gather: &mut dyn FnMut(&[f64]) -> Vec<f64>,
    ) {
        self.finish_setup(Some((rank, ranks, all_gather)));
    }
    /// The explicit stages on both sides, the link by the owners of the interface particles;
    /// the interface problem (F + D, the Anderson memory) on every rank, on the same values.
    fn owner_computes(&self) -> bool {
        true
    }
    /// Both sides' state; before a row, also the interface DOFs (the interface columns read
    /// them).
    fn gather_state(&mut self, what: Gather<'_>) {
        // Nothing to gather outside an owner-computes run (and nothing allocated: the run
        // loop calls this on every recorded step).
        if self.l.domain.advance().is_none() {
            return;
        }
        let link = &self.link;
        let mut sides: Vec<(&mut Sub, Vec<u32>)> = Vec::with_capacity(2);
        if let Some(s) = &mut self.s {
            sides.push((s, link.all.iter().map(|&(is, _)| is as u32).collect()));
        }
        sides.push((
            &mut self.l,
            link.all.iter().map(|&(_, il)| il as u32).collect(),
        ));
        for (k, (side, interface)) in sides.into_iter().enumerate() {
            match what.of_part(k) {
                (Some(only), to_root) => {
                    let mut dofs: Vec<u32> = only.iter().chain(&interface).copied().collect();
                    dofs.sort_unstable();
                    dofs.dedup();
                    side.domain
                        .gather_state(&mut side.state, Some(&dofs), to_root);
                }
                (None, to_root) => side.domain.gather_state(&mut side.state, None, to_root),
            }
        }
    }
    fn parts(&self) -> Parts<'_> {
        let mut parts = Parts::new();
        if let Some(s) = &self.s {
            parts.push(Part {
                name: "S",
                level: 0,
                domain: &s.domain,
                state: &s.state,
            });
        }
        parts.push(Part {
            name: "L",
            level: usize::from(self.s.is_some()),
            domain: &self.l.domain,
            state: &self.l.state,
        });
        parts
    }

    fn step_uses(&self) -> Vec<StepUse> {
        let big = self.macro_step();
        match &self.s {
            Some(_) => vec![
                StepUse {
                    part: 0,
                    dt: self.spec.dt,
                },
                StepUse { part: 1, dt: big },
            ],
            None => vec![StepUse { part: 0, dt: big }],
        }
    }

    fn columns(&self) -> &'static [&'static str] {
        if self.s.is_some() {
            &COLUMNS
        } else {
            &[]
        }
    }

    fn record(&self, row: &mut Vec<f64>) {
        if let Some(i) = self.interface() {
            row.extend([
                i.interface_energy,
                i.interface_stored,
                i.invariant_drift,
                i.constraint_residual,
                i.velocity_jump,
            ]);
        }
    }

    fn report(&self) -> Vec<(&'static str, f64)> {
        match self.interface() {
            Some(i) => vec![
                ("interface_energy", i.interface_energy),
                ("interface_stored", i.interface_stored),
                ("invariant_drift", i.invariant_drift),
                ("invariant_drift_max", self.link.max_invariant_drift),
                ("constraint_residual_max", self.link.max_residual),
                ("velocity_jump_max", self.link.max_jump),
                ("displacement_drift_max", self.link.max_drift),
                ("multipliers", self.link.dof_s.len() as f64),
                ("interface_setup_seconds", self.link.setup_seconds),
                ("interface_iterations", self.link.iterations as f64),
                ("interface_iterations_max", self.link.max_iterations as f64),
            ],
            None => Vec::new(),
        }
    }

    /// Both parts (L, then S when there is one), then the interface: Λ_n, Λ_{n+1}, the last
    /// fine multiplier, the fine accumulator, Ṽ_{n+1}, the interface powers of the next
    /// predictors, C at t = 0 and now, the residual and the running extremes, the compensated
    /// interface work, the iteration counts, and the Anderson memory (it carries across coarse
    /// steps). The factorised operator is rebuilt from the scene and not saved.
    fn save(&self, w: &mut checkpoint::Writer) -> Result<(), checkpoint::CheckpointError> {
        checkpoint::save_part(w, &self.l.domain, &self.l.state);
        w.u8(u8::from(self.s.is_some()));
        if let Some(s) = &self.s {
            checkpoint::save_part(w, &s.domain, &s.state);
        }
        let k = &self.link;
        for v in [&k.lam_n, &k.lam_new, &k.lam_s, &k.acc, &k.w_l] {
            w.f64s(v);
        }
        for x in [
            k.next_power_s,
            k.next_power_l,
            k.c0,
            k.c_now,
            k.max_invariant_drift,
            k.residual,
            k.max_residual,
            k.max_jump,
            k.max_drift,
            k.w_if.sum,
            k.w_if.c,
        ] {
            w.f64(x);
        }
        w.u64(k.iterations);
        w.u64(k.max_iterations as u64);
        let a = &self.anderson;
        match &a.prev {
            Some((x, g)) => {
                w.u8(1);
                w.f64s(x.as_slice());
                w.f64s(g.as_slice());
            }
            None => w.u8(0),
        }
        w.u64(a.dx.len() as u64);
        for (x, g) in a.dx.iter().zip(&a.dg) {
            w.f64s(x.as_slice());
            w.f64s(g.as_slice());
        }
        Ok(())
    }

    fn restore(
        &mut self,
        r: &mut checkpoint::Reader<'_>,
    ) -> Result<(), checkpoint::CheckpointError> {
        checkpoint::restore_part(r, &mut self.l.domain, &mut self.l.state)?;
        let has_s = r.u8("fine side")? == 1;
        if has_s != self.s.is_some() {
            return Err(checkpoint::CheckpointError::Mismatch(
                "PrakashHjelmstad: the number of subdomains differs".into(),
            ));
        }
        if let Some(s) = &mut self.s {
            checkpoint::restore_part(r, &mut s.domain, &mut s.state)?;
        }
        let n = self.link.lam_n.len();
        let k = &mut self.link;
        r.f64s_into("multipliers", &mut k.lam_n)?;
        r.f64s_into("multipliers", &mut k.lam_new)?;
        r.f64s_into("fine multipliers", &mut k.lam_s)?;
        r.f64s_into("fine accumulator", &mut k.acc)?;
        r.f64s_into("free velocities of L", &mut k.w_l)?;
        k.next_power_s = r.f64("interface power")?;
        k.next_power_l = r.f64("interface power")?;
        k.c0 = r.f64("interface term")?;
        k.c_now = r.f64("interface term")?;
        k.max_invariant_drift = r.f64("invariant drift")?;
        k.residual = r.f64("residual")?;
        k.max_residual = r.f64("residual")?;
        k.max_jump = r.f64("velocity jump")?;
        k.max_drift = r.f64("displacement drift")?;
        k.w_if = Compensated {
            sum: r.f64("interface work")?,
            c: r.f64("interface work")?,
        };
        k.iterations = r.u64("iterations")?;
        k.max_iterations = r.u64("iterations")? as usize;
        let vector = |r: &mut checkpoint::Reader<'_>| -> Result<nalgebra::DVector<f64>, checkpoint::CheckpointError> {
            let v = r.f64s("accelerator memory")?;
            if v.len() != n {
                return Err(checkpoint::CheckpointError::Mismatch(format!(
                    "PrakashHjelmstad: {} multipliers saved, {n} here",
                    v.len()
                )));
            }
            Ok(nalgebra::DVector::from_vec(v))
        };
        let a = &mut self.anderson;
        a.prev = match r.u8("accelerator memory")? {
            1 => Some((vector(r)?, vector(r)?)),
            _ => None,
        };
        let cols = r.u64("accelerator memory")?;
        if cols > Anderson::MEMORY as u64 {
            return Err(checkpoint::CheckpointError::Mismatch(format!(
                "PrakashHjelmstad: {cols} accelerator columns saved, at most {} kept",
                Anderson::MEMORY
            )));
        }
        a.dx.clear();
        a.dg.clear();
        for _ in 0..cols {
            a.dx.push(vector(r)?);
            a.dg.push(vector(r)?);
        }
        Ok(())
    }

    fn describe(&self) -> Vec<String> {
        let me = &self.spec;
        let b = &self.built;
        let big = self.macro_step();
        let mut out = vec![format!(
            "PrakashHjelmstad: dt = {:.4e} s (S), m = {} ({}), m dt = {:.4e} s (L); multiplier {:?}",
            me.dt, b.m, b.ratio_source, big, me.multiplier
        )];
        let gl = stability::gershgorin(&self.l.domain);
        let Some(s) = &self.s else {
            out.push(format!(
                "  one subdomain L ({} facets, {} particles, {} touched by no facet): central difference with m dt; stable step {:.4e} s",
                b.facets_l,
                self.l.domain.n_particles(),
                b.untouched,
                gl.dt
            ));
            return out;
        };
        let gs = stability::gershgorin(&s.domain);
        out.push(format!(
            "  S: {} facets, {} particles; L: {} facets, {} particles ({} touched by no facet)",
            b.facets_s,
            s.domain.n_particles(),
            b.facets_l,
            self.l.domain.n_particles(),
            b.untouched
        ));
        out.push(format!(
            "  interface: {} particles with a copy on each side, {} multipliers, {} interface DOFs prescribed on both copies; dense interface operator {}x{} factorised once ({:.3} s); per coarse step: 2 x m fine substeps (free pass + real pass) and one solve, plus m substeps per interface iteration (at most {}, Anderson-accelerated chord steps, while the constraint residual exceeds {:.1e} of the interface velocity scale; with too few on a cracking S the residual left can put energy in: watch constraint_residual_max)",
            b.interface_particles,
            self.link.dof_s.len(),
            self.link.pinned.len(),
            self.link.dof_s.len(),
            self.link.dof_s.len(),
            self.link.setup_seconds,
            me.iterations,
            me.tolerance
        ));
        out.push(format!(
            "  mass split Balanced: share of S copies min {:.3}, max {:.3}, mean {:.3}",
            b.share_s.0, b.share_s.1, b.share_s.2
        ));
        out.push(format!(
            "  stable steps (Gershgorin): S {:.4e} s (dt = {:.3} of it, particle {}), L {:.4e} s (m dt = {:.3} of it, particle {})",
            gs.dt,
            me.dt / gs.dt,
            gs.particle,
            gl.dt,
            big / gl.dt,
            gl.particle
        ));
        out
    }
}

ldpm_engine::register_integrator!("PrakashHjelmstad", PrakashHjelmstad);
