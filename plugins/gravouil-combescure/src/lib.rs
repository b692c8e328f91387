//! Integrator "GravouilCombescure": multi-time-step explicit integration of two subdomains
//! coupled by interface Lagrange multipliers (Gravouil & Combescure 2001, as in Kruis & Vorel
//! 2023, eqs. 4–33; DESIGN §6).
//!
//! The splitter's partition gives the short-step subdomain S (fine step Δt) and the long-step
//! subdomain L (coarse step mΔt, m ≥ 1 an integer). A particle touched by facets of both sides
//! is an *interface particle*: it has one copy in each subdomain, and its mass, rotational
//! inertia and applied loads are split between the copies (see [`MassSplit`]). Particles
//! touched by no facet go to L. The Boolean matrices are B_L = +1, B_S = −1 on the interface
//! DOFs, so with lumped masses the interface matrix (eq. 32) is diagonal,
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
//! Choices this implementation makes, beyond the paper:
//! - *Prescribed DOFs on the interface* are prescribed on both copies (same motion) and are
//!   dropped from the multiplier system (λ = 0 there), so they are not constrained twice; the
//!   reactions of the two copies add up to the reaction of the particle.
//! - *Mass-proportional damping* C = cM is solved implicitly in each free velocity, as central
//!   difference does; the link then changes velocity by Δtγ q̈/(1 + Δtγc), so the interface
//!   matrix uses m_i(1 + Δtγc) in place of m_i. With c = 0 this is the paper's scheme.
//! - *Energy ledger*: each domain accumulates the work of its interface force −Bᵀλ on its
//!   displacement increments (trapezoidal, like the other work terms), so the run's energy
//!   balance closes; −(W_iface,S + W_iface,L) is the energy the interface dissipates (≥ 0 for
//!   the GC scheme), reported as `interface_energy`.
//! - With γ > ½ the step is reported to the stability check as Δt√(2γ) (explicit Newmark
//!   β = 0 is stable for ωΔt ≤ √(2/γ)).
//! - With no S facet the integrator is central difference with step mΔt on one domain L;
//!   with m = 1 and any partition it reproduces central difference to round-off.

// The per-DOF loops index several structure-of-arrays vectors at once, as the engine's
// explicit stages do.
#![allow(clippy::needless_range_loop)]

use ldpm_engine::exec::Exec;
use ldpm_engine::explicit;
use ldpm_engine::integrator::{BuildError, IntegratorSpec, Part, Parts, State, StepUse, Stepper};
use ldpm_engine::model::{Domain, Model};
use ldpm_engine::plan::SplitPlan;
use ldpm_engine::stability;

/// Interface diagnostics of a two-level run.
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
    /// Gravouil–Combescure multi-time-step integrator on subdomains S (Δt) and L (mΔt): the
    /// parameters. [`IntegratorSpec::build`] builds the running integrator.
    #[summary = "multi-time-step explicit integration (Gravouil-Combescure): subdomain S with dt, L with m dt, coupled by interface Lagrange multipliers"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct GravouilCombescure {
        /// fine step of subdomain S
        pub dt: f64, unit "s";
        /// integer step ratio m >= 1: L advances with m dt
        pub ratio: Option<usize>, unit "-", optional "the splitter's suggested ratio";
        /// Newmark gamma of S (0.5..1; > 0.5 adds numerical damping)
        pub gamma_s: f64 = 0.5, unit "-";
        /// Newmark gamma of L (0.5..1)
        pub gamma_l: f64 = 0.5, unit "-";
        /// mass-proportional damping coefficient c (C = c M)
        pub damping: f64 = 0.0, unit "1/s";
        /// interface mass split: Balanced (share ~ stiffness x stable step^2 of each side) or
        /// Stiffness (share ~ stiffness)
        pub mass_split: MassSplit = Balanced, unit "-";
    }
}

/// One subdomain with its state and Newmark γ.
struct Sub {
    domain: Domain,
    state: State,
    gamma: f64,
}

/// The interface: the multiplier system over the free interface DOFs, and every interface
/// DOF for the diagnostics. Indices are flat DOF indices of the two domains.
#[derive(Default)]
struct Link {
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
    /// Free velocity of L at the start of the coarse step, ẇ^L_k.
    w_l_k: Vec<f64>,
    /// Free velocity of L at the end of the coarse step, ẇ^L_{k+1}.
    w_l_k1: Vec<f64>,
    /// Multiplier λ of the last fine step (force +λ on S).
    lambda_s: Vec<f64>,
    /// Multiplier λ_k of the last coarse step (force −λ on L).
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
    /// Largest velocity jump at a coarse step so far [m/s].
    max_jump: f64,
    /// Largest displacement drift at a coarse step so far [m].
    max_drift: f64,
}

/// What setup built, for `describe`.
struct Built {
    m: usize,
    ratio_source: &'static str,
    untouched: usize,
    interface_particles: usize,
    share_s: (f64, f64, f64),
    facets_s: usize,
    facets_l: usize,
}

/// The running Gravouil–Combescure integrator: the two subdomains, their interface and the
/// parameters it was built with.
pub struct GravouilCombescureStepper {
    /// The parameters.
    spec: GravouilCombescure,
    /// Subdomain L (coarse step mΔt); the whole model when S is empty.
    l: Sub,
    /// Subdomain S (fine step Δt), if any facet is in S.
    s: Option<Sub>,
    link: Link,
    built: Built,
}

impl GravouilCombescure {
    /// A GC integrator with fine step `dt` [s], ratio `ratio` (None: the splitter's), γ_S =
    /// γ_L = ½, no damping and the balanced mass split.
    pub fn new(dt: f64, ratio: Option<usize>) -> Self {
        GravouilCombescure {
            dt,
            ratio,
            gamma_s: 0.5,
            gamma_l: 0.5,
            damping: 0.0,
            mass_split: MassSplit::Balanced,
        }
    }

    fn coarse(&self, m: usize) -> f64 {
        m as f64 * self.dt
    }

    /// Ranges: Δt > 0 finite, m ≥ 1, γ_S and γ_L in [½, 1], c ≥ 0 finite.
    fn check(&self) -> Result<(), String> {
        if !(self.dt > 0.0 && self.dt.is_finite()) {
            return Err(format!("dt must be > 0 s, got {}", self.dt));
        }
        if self.ratio == Some(0) {
            return Err("ratio must be an integer >= 1, got 0".into());
        }
        for (name, g) in [("gamma_s", self.gamma_s), ("gamma_l", self.gamma_l)] {
            if !(0.5..=1.0).contains(&g) {
                return Err(format!("{name} must be in [0.5, 1], got {g}"));
            }
        }
        if !(self.damping >= 0.0 && self.damping.is_finite()) {
            return Err(format!("damping must be >= 0 1/s, got {}", self.damping));
        }
        Ok(())
    }
}

impl GravouilCombescureStepper {
    /// The ratio m in use.
    pub fn ratio_in_use(&self) -> usize {
        self.built.m
    }

    /// Largest velocity jump |v_L − v_S| and displacement drift |u_L − u_S| over the interface
    /// DOFs seen at the coarse steps so far [m/s, m].
    pub fn interface_extremes(&self) -> (f64, f64) {
        (self.link.max_jump, self.link.max_drift)
    }

    /// Number of multipliers (free interface DOFs) and of interface DOFs prescribed on both
    /// copies.
    pub fn multiplier_count(&self) -> (usize, usize) {
        (self.link.dof_s.len(), self.link.pinned.len())
    }

    /// Interface diagnostics now (None with one subdomain).
    pub fn interface(&self) -> Option<InterfaceReport> {
        let s = self.s.as_ref()?;
        let (mut jump, mut drift) = (0.0f64, 0.0f64);
        for &(is, il) in &self.link.all {
            jump = jump.max((self.l.state.v[il] - s.state.v[is]).abs());
            drift = drift.max((self.l.state.u[il] - s.state.u[is]).abs());
        }
        Some(InterfaceReport {
            interface_energy: -(s.state.ledger.interface_work + self.l.state.ledger.interface_work),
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
    d.global
        .binary_search(&p)
        .expect("interface particle in both domains")
}

impl IntegratorSpec for GravouilCombescure {
    fn fine_step(&self) -> f64 {
        self.dt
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

impl GravouilCombescure {
    /// Build the running integrator on a plan of one level (central difference with mΔt on
    /// the whole model) or two (level 0 = S with Δt, level 1 = L with mΔt), with initial
    /// accelerations at t = 0. The ratio m is the given one, else the splitter's suggestion.
    pub fn stepper(
        &self,
        model: &Model,
        plan: &SplitPlan,
    ) -> Result<GravouilCombescureStepper, BuildError> {
        if plan.n_levels > 2 {
            return Err(BuildError::Levels {
                integrator: "GravouilCombescure",
                levels: plan.n_levels,
                max: 2,
                hint: "; give it a splitter with two levels (Region, ByStableStep, ByMaterial)",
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
        let info = Sides {
            s_facets: &fine.facets,
            l_facets: &coarse.facets,
            interface: &fine.interface,
        };
        self.stepper_on(model, info, m, ratio_source)
    }

    fn stepper_on(
        &self,
        model: &Model,
        info: Sides<'_>,
        m: usize,
        ratio_source: &'static str,
    ) -> Result<GravouilCombescureStepper, BuildError> {
        let c = self.damping;
        let (dt, big) = (self.dt, self.coarse(m));
        // Particles touched by no facet go to L.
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
            interface_particles: info.interface.len(),
            share_s: (0.0, 0.0, 0.0),
            facets_s: info.s_facets.len(),
            facets_l: info.l_facets.len(),
        };
        if info.s_facets.is_empty() {
            // One domain: central difference with step mΔt.
            let mut d = Domain::subset(model, info.l_facets, &untouched, &|_| 1.0);
            let mut s = State::zeros(d.n_dofs(), big);
            explicit::initialize(&mut d, &mut s, 0.0, c);
            return Ok(GravouilCombescureStepper {
                spec: self.clone(),
                l: Sub {
                    domain: d,
                    state: s,
                    gamma: self.gamma_l,
                },
                s: None,
                link: Link::default(),
                built,
            });
        }
        let (share_s, share_l, share_stats) =
            self.interface_shares(model, &info, &untouched, dt, big);
        built.share_s = share_stats;
        let mut ds = Domain::subset(model, info.s_facets, &[], &|p| share_s[p as usize]);
        let mut dl = Domain::subset(model, info.l_facets, &untouched, &|p| share_l[p as usize]);
        // A suggested ratio comes from local stable steps before the interface masses are
        // split: keep m·Δt within 0.95 of the guaranteed stable step of L as built.
        let mut m = m;
        if self.ratio.is_none() {
            let bound = stability::gershgorin(&dl).dt / (2.0 * self.gamma_l).sqrt();
            let cap = ((0.95 * bound / dt).floor() as usize).max(1);
            if cap < m {
                m = cap;
                built.m = m;
                built.ratio_source = "suggested by the splitter, capped at 0.95 of L's stable step";
            }
        }
        let big = self.coarse(m);
        let mut ss = State::zeros(ds.n_dofs(), dt);
        let mut sl = State::zeros(dl.n_dofs(), big);
        explicit::initialize(&mut ds, &mut ss, 0.0, c);
        explicit::initialize(&mut dl, &mut sl, 0.0, c);
        let mut link = self.link(&ds, &dl, info.interface, model.ndof(), big);
        self.couple_initial(&mut link, (&ds, &mut ss), (&dl, &mut sl), big);
        ss.ledger.initial_kinetic = ss.shadow_kinetic(&ds.mass);
        sl.ledger.initial_kinetic = sl.shadow_kinetic(&dl.mass);
        Ok(GravouilCombescureStepper {
            spec: self.clone(),
            l: Sub {
                domain: dl,
                state: sl,
                gamma: self.gamma_l,
            },
            s: Some(Sub {
                domain: ds,
                state: ss,
                gamma: self.gamma_s,
            }),
            link,
            built,
        })
    }

    /// The share of each interface particle's mass, inertia and loads that goes to its S copy
    /// and to its L copy ([`MassSplit`]), from the Gershgorin rows of each side with full
    /// masses; 1 for particles off the interface. Also (min, max, mean) of the S shares.
    fn interface_shares(
        &self,
        model: &Model,
        info: &Sides<'_>,
        untouched: &[u32],
        dt: f64,
        big: f64,
    ) -> (Vec<f64>, Vec<f64>, (f64, f64, f64)) {
        let np = model.n_particles();
        // Shares of the interface particles: from the Gershgorin rows of each side with full
        // masses.
        let s_full = Domain::subset(model, info.s_facets, &[], &|_| 1.0);
        let l_full = Domain::subset(model, info.l_facets, untouched, &|_| 1.0);
        let rows_s = stability::gershgorin_rows(&s_full);
        let rows_l = stability::gershgorin_rows(&l_full);
        let mut is_iface = vec![false; np];
        for &p in info.interface {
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
        for &p in info.interface {
            let rs = row_max(&rows_s, local_of(&s_full, p) * nd, nd);
            let rl = row_max(&rows_l, local_of(&l_full, p) * nd, nd);
            let (ws, wl) = match self.mass_split {
                MassSplit::Balanced => (rs / w2_s, rl / w2_l),
                MassSplit::Stiffness => (rs, rl),
            };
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
        let stats = if info.interface.is_empty() {
            (0.0, 0.0, 0.0)
        } else {
            (lo, hi, sum / info.interface.len() as f64)
        };
        (share_s, share_l, stats)
    }

    /// The multiplier system over the interface DOFs of S (`ds`) and L (`dl`) that are not
    /// prescribed: A_ii = mΔt γ_L k_L + Δt γ_S k_S with k = 1 / (m (1 + Δt γ c)); prescribed
    /// interface DOFs are pinned (prescribed on both copies, no multiplier).
    fn link(&self, ds: &Domain, dl: &Domain, interface: &[u32], nd: usize, big: f64) -> Link {
        let (dt, c) = (self.dt, self.damping);
        // The multiplier system: every interface DOF that is not prescribed.
        let mut link = Link::default();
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
                let k_s = 1.0 / (ds.mass[is] * (1.0 + dt * self.gamma_s * c));
                let k_l = 1.0 / (dl.mass[il] * (1.0 + big * self.gamma_l * c));
                link.dof_s.push(is);
                link.dof_l.push(il);
                link.k_s.push(k_s);
                link.k_l.push(k_l);
                link.a_inv
                    .push(1.0 / (big * self.gamma_l * k_l + dt * self.gamma_s * k_s));
            }
        }
        link
    }

    /// The coupling at t = 0, on the accelerations: a^L = ẅ^L − λ/m_L = a^S = ẅ^S + λ/m_S, so
    /// both copies start with the same acceleration; ẇ^L_0 = v^L_0 − mΔt γ_L q̈^L_0.
    fn couple_initial(
        &self,
        link: &mut Link,
        (ds, ss): (&Domain, &mut State),
        (dl, sl): (&Domain, &mut State),
        big: f64,
    ) {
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
            link.w_l_k[i] = sl.v[il] - big * self.gamma_l * q_l;
        }
        link.next_power_s = next_power(ss, &link.dof_s, &link.lambda_s);
        link.next_power_l = -next_power(sl, &link.dof_l, &link.lambda_l);
    }
}

/// The two sides of a two-level plan: model facet ids of S and of L, interface particles.
struct Sides<'a> {
    s_facets: &'a [u32],
    l_facets: &'a [u32],
    interface: &'a [u32],
}

const COLUMNS: [&str; 3] = ["interface_energy", "velocity_jump", "displacement_drift"];

impl Stepper for GravouilCombescureStepper {
    fn macro_step(&self) -> f64 {
        self.spec.coarse(self.built.m)
    }

    fn advance(&mut self, t: f64) {
        let dt = self.spec.dt;
        let c = self.spec.damping;
        let m = self.built.m;
        let big = m as f64 * dt;
        let t_new = t + big;
        let GravouilCombescureStepper { l, s, link, .. } = self;
        let Some(s) = s.as_mut() else {
            // One domain: central difference with step mΔt.
            predict(&l.domain, &mut l.state, l.gamma, t_new, c, 0.0);
            explicit::evaluate(&mut l.domain, &mut l.state, t_new);
            free(&l.domain, &mut l.state, l.gamma, t_new, c);
            finish(&l.domain, &mut l.state, c, 0.0);
            return;
        };
        // 1. L: predictor, forces at k+1, free acceleration and velocity.
        predict(
            &l.domain,
            &mut l.state,
            l.gamma,
            t_new,
            c,
            link.next_power_l,
        );
        explicit::evaluate(&mut l.domain, &mut l.state, t_new);
        free(&l.domain, &mut l.state, l.gamma, t_new, c);
        let v = &l.state.v[..];
        for (w, &d) in link.w_l_k1.iter_mut().zip(&link.dof_l) {
            *w = v[d];
        }
        // 2. S: m fine steps, each coupled through the interpolated free velocity of L.
        let hs = dt * s.gamma;
        for j in 0..m {
            let tj = t + (j + 1) as f64 * dt;
            predict(&s.domain, &mut s.state, s.gamma, tj, c, link.next_power_s);
            explicit::evaluate(&mut s.domain, &mut s.state, tj);
            free(&s.domain, &mut s.state, s.gamma, tj, c);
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
            finish(&s.domain, st, c, power);
        }
        // 3. L: link acceleration from λ_{k+1} = λ_{k,m} (eq. 11).
        // With the final state of both sides: the velocity jump and displacement drift over
        // the interface.
        let hl = big * l.gamma;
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
        finish(&l.domain, &mut l.state, c, -power);
        std::mem::swap(&mut link.w_l_k, &mut link.w_l_k1);
        link.max_jump = link.max_jump.max(jump);
        link.max_drift = link.max_drift.max(drift);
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
        let big = self.spec.coarse(self.built.m);
        let eff = |dt: f64, g: f64| dt * (2.0 * g).sqrt();
        match &self.s {
            Some(_) => vec![
                StepUse {
                    part: 0,
                    dt: eff(self.spec.dt, self.spec.gamma_s),
                },
                StepUse {
                    part: 1,
                    dt: eff(big, self.spec.gamma_l),
                },
            ],
            None => vec![StepUse {
                part: 0,
                dt: eff(big, self.spec.gamma_l),
            }],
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
            row.extend([i.interface_energy, i.velocity_jump, i.displacement_drift]);
        }
    }

    fn report(&self) -> Vec<(&'static str, f64)> {
        match self.interface() {
            Some(i) => vec![
                ("interface_energy", i.interface_energy),
                ("velocity_jump_max", self.link.max_jump),
                ("displacement_drift_max", self.link.max_drift),
                ("multipliers", self.link.dof_s.len() as f64),
            ],
            None => Vec::new(),
        }
    }

    fn describe(&self) -> Vec<String> {
        let (r, me) = (self, &self.spec);
        let b = &r.built;
        let big = me.coarse(b.m);
        let mut out = vec![format!(
            "GravouilCombescure: dt = {:.4e} s (S), m = {} ({}), m dt = {:.4e} s (L); gamma_S = {}, gamma_L = {}, damping {} 1/s",
            me.dt, b.m, b.ratio_source, big, me.gamma_s, me.gamma_l, me.damping
        )];
        let gl = stability::gershgorin(&r.l.domain);
        let Some(s) = &r.s else {
            out.push(format!(
                "  one subdomain L ({} facets, {} particles, {} touched by no facet): central difference with m dt; stable step {:.4e} s",
                b.facets_l,
                r.l.domain.n_particles(),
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
            r.l.domain.n_particles(),
            b.untouched
        ));
        out.push(format!(
            "  interface: {} particles with a copy on each side, {} multipliers, {} interface DOFs prescribed on both copies (not in the multiplier system)",
            b.interface_particles,
            r.link.dof_s.len(),
            r.link.pinned.len()
        ));
        out.push(format!(
            "  mass split {:?}: share of S copies min {:.3}, max {:.3}, mean {:.3}",
            me.mass_split, b.share_s.0, b.share_s.1, b.share_s.2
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
