//! Time integrators: a registered [`IntegratorSpec`] is plain parameters; building it against a
//! model and a split plan gives the running [`Stepper`], which advances the state of its parts
//! (one domain per level, or more) and reports its own diagnostics. This module also holds the
//! per-domain [`State`] a stepper advances and its energy [`Ledger`].

use crate::checkpoint::{CheckpointError, Reader, Writer};
use crate::exec::Exec;
use crate::model::{Domain, Model};
use crate::plan::{PlanError, SplitPlan};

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
    /// Owner-computes ([`crate::dist::owner`]): this rank's tree pieces of the predictor's work
    /// sums, not yet reduced over the ranks and not yet in the ledger. The corrector of the same
    /// step ([`crate::explicit::correct_gamma`]) reduces them with its own in one collective
    /// and adds them first: the ledger's sums in the one-process order, one collective fewer
    /// per step. `None` between steps (and always outside owner-computes).
    pub pending_predictor: Option<Vec<crate::dist::sums::TreePiece<3>>>,
}

impl State {
    /// What each of [`State::per_dof`] is, in its order (a checkpoint's words for them).
    pub const PER_DOF_NAMES: [&'static str; 7] = [
        "displacements",
        "velocities",
        "accelerations",
        "displacement increments",
        "internal forces",
        "external forces",
        "reactions",
    ];

    /// The per-DOF arrays of the state, in one fixed order: u, v, a, du, f_int, f_ext,
    /// reaction ([`State::PER_DOF_NAMES`]). What a checkpoint holds and a whole-state gather
    /// completes.
    pub fn per_dof(&self) -> [&Vec<f64>; 7] {
        [
            &self.u,
            &self.v,
            &self.a,
            &self.du,
            &self.f_int,
            &self.f_ext,
            &self.reaction,
        ]
    }

    /// [`State::per_dof`], mutable.
    pub fn per_dof_mut(&mut self) -> [&mut Vec<f64>; 7] {
        [
            &mut self.u,
            &mut self.v,
            &mut self.a,
            &mut self.du,
            &mut self.f_int,
            &mut self.f_ext,
            &mut self.reaction,
        ]
    }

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
            pending_predictor: None,
        }
    }

    /// The three kinetic energies of [`State::kinetic`], [`State::half_step_kinetic`] and
    /// [`State::shadow_kinetic`] in one pass over the DOFs, as the run loop checks them after
    /// every step. The sums run in the fixed order of the integrators' per-DOF passes
    /// ([`crate::explicit::chunk_tree`]: chunks of 512 DOFs, four lanes inside a chunk, chunks
    /// added along a fixed binary tree), an order that depends on the DOF count alone.
    pub fn kinetic_energies(&self, mass: &[f64]) -> KineticEnergies {
        let n = mass.len().min(self.v.len()).min(self.a.len());
        KineticEnergies::from_sums(crate::explicit::chunk_tree(n, &|r: std::ops::Range<
            usize,
        >| {
            self.kinetic_chunk(mass, r)
        }))
    }

    /// The sums of one chunk `dofs` of [`State::kinetic_energies`]: Σ m v², Σ m v_{n+½}²,
    /// Σ m (½v² − (Δt²/8) a²) [J] (before the halves), lane k mod 4 in ascending k, the lanes
    /// added as (0 + 1) + (2 + 3). A rank holding every DOF of a chunk computes it as one
    /// process does ([`crate::dist::sums`]).
    pub fn kinetic_chunk(&self, mass: &[f64], dofs: std::ops::Range<usize>) -> [f64; 3] {
        let (h, c) = (0.5 * self.dt, self.dt * self.dt / 8.0);
        let (m, v, a) = (&mass[dofs.clone()], &self.v[dofs.clone()], &self.a[dofs]);
        let mut w = [[0.0; 3]; 4];
        for (k, (m, (v, a))) in m.iter().zip(v.iter().zip(a)).enumerate() {
            let q = v + h * a;
            let l = &mut w[k % 4];
            l[0] += m * v * v;
            l[1] += m * q * q;
            l[2] += m * (0.5 * v * v - c * a * a);
        }
        [0, 1, 2].map(|s| (w[0][s] + w[1][s]) + (w[2][s] + w[3][s]))
    }

    /// Kinetic energy ½ vᵀ M v [J] (summed as in [`State::kinetic_energies`]).
    pub fn kinetic(&self, mass: &[f64]) -> f64 {
        self.kinetic_energies(mass).plain
    }

    /// Kinetic energy at the half step, ½ v_{n+½}ᵀ M v_{n+½} with v_{n+½} = v + ½Δt a [J]. On
    /// a stable linear run it stays below twice the conserved energy, whatever the step; on
    /// an unstable one it grows without bound.
    pub fn half_step_kinetic(&self, mass: &[f64]) -> f64 {
        self.kinetic_energies(mass).half_step
    }

    /// Shadow kinetic energy ½ vᵀ M v − (Δt²/8) aᵀ M a [J]: with the internal work it is
    /// conserved to round-off by central difference on a linear elastic system.
    pub fn shadow_kinetic(&self, mass: &[f64]) -> f64 {
        self.kinetic_energies(mass).shadow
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

impl KineticEnergies {
    /// The energies from the tree sums of [`State::kinetic_chunk`] (Σ m v², Σ m v_{n+½}²,
    /// the shadow sum).
    pub fn from_sums([plain, half, shadow]: [f64; 3]) -> Self {
        KineticEnergies {
            plain: 0.5 * plain,
            half_step: 0.5 * half,
            shadow,
        }
    }
}

/// One domain and its state, as a stepper exposes it.
#[derive(Clone, Copy)]
pub struct Part<'a> {
    /// Name for messages ("whole", "S", "L", "level 2").
    pub name: &'static str,
    /// The time level it runs on (0 = finest).
    pub level: usize,
    /// The domain.
    pub domain: &'a Domain,
    /// Its state.
    pub state: &'a State,
}

/// The parts of a stepper: up to three are held inline, so reading them after every step
/// allocates nothing.
pub type Parts<'a> = smallvec::SmallVec<[Part<'a>; 3]>;

/// A step size a stepper uses on a part, to be checked against the part's stable step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepUse {
    /// Index of the part (as in [`Stepper::parts`]).
    pub part: usize,
    /// The step to compare with the part's guaranteed stable step [s] (the step itself for
    /// central difference; Δt√(2γ) for explicit Newmark with γ > ½).
    pub dt: f64,
}

/// Why a stepper cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The split plan does not fit the model.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The integrator cannot run a plan with this many levels.
    #[error("the splitter's plan has {levels} levels but {integrator} runs at most {max}{hint}")]
    Levels {
        /// Integrator name.
        integrator: &'static str,
        /// Levels in the plan.
        levels: usize,
        /// Levels the integrator runs.
        max: usize,
        /// What to do instead (starts with "; " or is empty).
        hint: &'static str,
    },
    /// Anything else, in words.
    #[error("{0}")]
    Invalid(String),
}

/// A time integrator's parameters, as registered and written in a scene: plain data. Building
/// it gives the running [`Stepper`]; one spec can build any number of steppers (`ldpm compare`).
pub trait IntegratorSpec: Send + Sync {
    /// The finest step Δt [s] (what a splitter is told).
    fn fine_step(&self) -> f64;
    /// Build the stepper for `model` on the levels of `plan` (already validated and closed over
    /// tets), with initial accelerations at t = 0. Parallel set-up work runs on `exec`.
    fn build(
        &self,
        model: &Model,
        plan: &SplitPlan,
        exec: &Exec,
    ) -> Result<Box<dyn Stepper>, BuildError>;
    /// The same spec with fine step `dt` [s] and everything else unchanged (the step ratios
    /// between levels, Newmark parameters, damping): every level's step scales by
    /// `dt / fine_step()`. `ldpm compare --safety` uses it to run each integrator at a fraction
    /// of its own guaranteed stable step. `None` (the default) if the integrator cannot be
    /// rescaled; `ldpm compare` then runs it as given, with a note.
    fn with_fine_step(&self, _dt: f64) -> Option<Box<dyn IntegratorSpec>> {
        None
    }
}

/// What an owner-computes distributed run gathers of its parts' state before the run loop
/// reads it ([`Stepper::gather_state`]).
#[derive(Clone, Copy, Debug)]
pub enum Gather<'a> {
    /// The whole state, to every rank: before a snapshot (every rank writes its pieces) or a
    /// stop's message.
    Everywhere,
    /// The whole state, to rank 0 alone: before a checkpoint without pieces (rank 0 writes
    /// it; a distributed run's checkpoints have pieces and need no gather).
    ToRoot,
    /// Per part, the DOFs a history row reads (ascending; u, v and the reactions there), to
    /// rank 0 alone (it writes the row).
    Rows(&'a [Vec<u32>]),
}

impl Gather<'_> {
    /// What it gathers of part `k`: the DOFs (`None`: all) and whether to rank 0 alone.
    pub fn of_part(&self, k: usize) -> (Option<&[u32]>, bool) {
        match self {
            Gather::Everywhere => (None, false),
            Gather::ToRoot => (None, true),
            Gather::Rows(r) => (Some(&r[k][..]), true),
        }
    }
}

/// Whether steppers built from now on leave the set-up work the ranks of a distributed run
/// can share to [`Stepper::share_setup`] (see [`set_shared_setup`]).
static SHARED_SETUP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// The distributed front-end, before it builds the scene on every rank: `true` lets steppers
/// defer the set-up work that [`Stepper::share_setup`] will split among the ranks (and do it
/// in the first [`Stepper::advance`] if nobody calls it). A process that runs alone leaves it
/// `false`: every stepper then does all its set-up at build time.
pub fn set_shared_setup(on: bool) {
    SHARED_SETUP.store(on, std::sync::atomic::Ordering::SeqCst);
}

/// See [`set_shared_setup`].
pub fn shared_setup() -> bool {
    SHARED_SETUP.load(std::sync::atomic::Ordering::SeqCst)
}

/// A running integrator: the state of its parts and how to advance it.
pub trait Stepper: Send {
    /// Time advanced by one call of [`Stepper::advance`] [s].
    fn macro_step(&self) -> f64;
    /// Advance from time `t` to `t + macro_step()`.
    fn advance(&mut self, t: f64);
    /// The domains and their states (read after every step; must not allocate for up to three
    /// parts).
    fn parts(&self) -> Parts<'_>;
    /// The step sizes used on each part, for the stability check.
    fn step_uses(&self) -> Vec<StepUse>;
    /// Names of this integrator's own history columns (after the energy columns).
    fn columns(&self) -> &'static [&'static str] {
        &[]
    }
    /// Append the current values of [`Stepper::columns`] to `row` (one per column, no
    /// allocation: `row` has room).
    fn record(&self, _row: &mut Vec<f64>) {}
    /// Named diagnostics for the run summary (e.g. the interface energy [J]).
    fn report(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
    /// Wall time [s] spent so far in this stepper's own named stages besides the force
    /// evaluations (GC: `interface`, the multiplier solves and link corrections), for the
    /// run's time breakdown. Default: none.
    fn stage_seconds(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
    /// Lines for `ldpm check` describing what was built.
    fn describe(&self) -> Vec<String> {
        Vec::new()
    }
    /// Write everything this stepper carries from one macro step to the next into `w`: every
    /// part's domain and state ([`crate::checkpoint::save_part`]) and the integrator's own
    /// state (multipliers, interpolation state, accelerator memory, running extremes), so
    /// that [`Stepper::restore`] on a stepper freshly built from the same scene continues bit
    /// for bit. The default refuses: a third-party stepper is not checkpointed unless it says
    /// how.
    fn save(&self, _w: &mut Writer) -> Result<(), CheckpointError> {
        Err(CheckpointError::Unsupported)
    }
    /// Restore what [`Stepper::save`] wrote, into a stepper freshly built from the same scene
    /// (same model, plan and parameters). The default refuses.
    fn restore(&mut self, _r: &mut Reader<'_>) -> Result<(), CheckpointError> {
        Err(CheckpointError::Unsupported)
    }
    /// Call `f` on every part's domain, mutably, in part order: the run loop calls
    /// [`crate::model::Domain::between_macro_steps`] on each between two macro steps (a
    /// distributed run moving assembly chunks between ranks, [`crate::dist::rebalance`]), when
    /// no saved copy of a domain's facet state is pending inside the stepper. The default
    /// (none) keeps the chunks where the first partition put them. Must not allocate.
    fn each_domain_mut(&mut self, f: &mut dyn FnMut(&mut crate::model::Domain)) {
        let _ = f;
    }
    /// A distributed run, a collective, once every rank has loaded the scene and before the
    /// partition's exchanges are set (every part still whole on every rank): set-up work the
    /// ranks may share, this rank `rank` of `ranks`, through `all_gather` (every rank's values
    /// concatenated in rank order). Whatever it computes must be the bits one process computes
    /// alone (in [`Stepper::advance`]'s first call, say). The default: nothing (all set-up done
    /// at build time).
    fn share_setup(
        &mut self,
        rank: usize,
        ranks: usize,
        all_gather: &mut dyn FnMut(&[f64]) -> Vec<f64>,
    ) {
        let _ = (rank, ranks, all_gather);
    }
    /// Whether a distributed run may advance each particle on its owner only
    /// ([`crate::dist::owner`]): every pass of this stepper over a domain's DOFs goes through
    /// the explicit stages of [`crate::explicit`], and any loop of its own (an interface's
    /// links) touches only the DOFs the rank advances and gets every value owned elsewhere
    /// through the domain's exchange ([`crate::dist::ChunkExchange::all_gather_rows`]); the
    /// stepper must then implement [`Stepper::gather_state`]. The default: no (every rank
    /// advances every particle).
    fn owner_computes(&self) -> bool {
        false
    }
    /// In an owner-computes distributed run, a collective: complete every part's state from
    /// the ranks that own it ([`crate::model::Domain::gather_state`]) as `what` says, before
    /// the run loop reads it. The default does nothing.
    fn gather_state(&mut self, what: Gather<'_>) {
        let _ = what;
    }
}

impl<S: Stepper + ?Sized> Stepper for Box<S> {
    fn macro_step(&self) -> f64 {
        (**self).macro_step()
    }
    fn advance(&mut self, t: f64) {
        (**self).advance(t)
    }
    fn parts(&self) -> Parts<'_> {
        (**self).parts()
    }
    fn step_uses(&self) -> Vec<StepUse> {
        (**self).step_uses()
    }
    fn columns(&self) -> &'static [&'static str] {
        (**self).columns()
    }
    fn record(&self, row: &mut Vec<f64>) {
        (**self).record(row)
    }
    fn report(&self) -> Vec<(&'static str, f64)> {
        (**self).report()
    }
    fn stage_seconds(&self) -> Vec<(&'static str, f64)> {
        (**self).stage_seconds()
    }
    fn describe(&self) -> Vec<String> {
        (**self).describe()
    }
    fn save(&self, w: &mut Writer) -> Result<(), CheckpointError> {
        (**self).save(w)
    }
    fn restore(&mut self, r: &mut Reader<'_>) -> Result<(), CheckpointError> {
        (**self).restore(r)
    }
    fn owner_computes(&self) -> bool {
        (**self).owner_computes()
    }
    fn share_setup(
        &mut self,
        rank: usize,
        ranks: usize,
        all_gather: &mut dyn FnMut(&[f64]) -> Vec<f64>,
    ) {
        (**self).share_setup(rank, ranks, all_gather)
    }
    fn gather_state(&mut self, what: Gather<'_>) {
        (**self).gather_state(what)
    }
    fn each_domain_mut(&mut self, f: &mut dyn FnMut(&mut crate::model::Domain)) {
        (**self).each_domain_mut(f)
    }
}

#[cfg(test)]
mod tests {
    use super::State;

    #[test]
    fn kinetic_energies_sum_chunks_of_512_dofs_along_the_fixed_tree() {
        // 20 chunks: the root splits after 10 (two leaves of at most 16 chunks), so the sum is
        // (chunks 0..10 in order) + (chunks 10..20 in order), each chunk in four lanes.
        let n = 10_000;
        let mut s = State::zeros(n, 3.7e-7);
        let mass: Vec<f64> = (0..n).map(|k| 1e-3 * (1.0 + (k % 7) as f64)).collect();
        for k in 0..n {
            let x = k as f64;
            s.v[k] = (0.37 * x).sin() * 1e-2;
            s.a[k] = (0.11 * x).cos() * 3e4;
        }
        let chunk = |a: usize, b: usize| {
            let mut w = [0.0; 4];
            for k in a..b {
                w[k % 4] += mass[k] * s.v[k] * s.v[k];
            }
            (w[0] + w[1]) + (w[2] + w[3])
        };
        let leaf = |a: usize, b: usize| {
            let mut t = 0.0;
            let mut k = a;
            while k < b {
                t += chunk(k, (k + 512).min(b));
                k += 512;
            }
            t
        };
        let expected = 0.5 * (leaf(0, 5120) + leaf(5120, n));
        let e = s.kinetic_energies(&mass);
        assert_eq!(e.plain.to_bits(), expected.to_bits());
        assert_eq!(e.plain.to_bits(), s.kinetic(&mass).to_bits());
        // One sequential sum differs in the last bits here: the test sees the order.
        let sequential = 0.5 * (0..n).map(|k| mass[k] * s.v[k] * s.v[k]).sum::<f64>();
        assert_ne!(e.plain.to_bits(), sequential.to_bits());
        assert!((e.plain - sequential).abs() <= 1e-13 * e.plain);
        // At rest all three are +0.
        let rest = State::zeros(n, 1e-7).kinetic_energies(&mass);
        assert_eq!(rest.plain.to_bits(), 0.0f64.to_bits());
        assert_eq!(rest.shadow.to_bits(), 0.0f64.to_bits());
    }
}
