//! Material "DamageLattice": the LDPM fracture law of Cusatis, Pelessone & Mencarelli (2011),
//! "Lattice Discrete Particle Model (LDPM) for failure behavior of concrete. I: Theory",
//! Cement & Concrete Composites 33:881–890 (DESIGN §5), in the paper's incremental form.
//! `docs/csl-vs-jax-ldpm.md` lists every formula, where it differs from jax-ldpm (and the
//! Abaqus VUMAT it follows), and which of the peer's variants are offered as parameters.
//!
//! # Equations (defaults: the paper)
//!
//! E_N = E0, E_T = α E0. The law is stress-based and incremental: every branch starts from
//! the tractions of the last update (the engine's [`FacetPoint::previous_stress`]) and the
//! (total) strains of the last update (in the history).
//!
//! **Tension and tension–shear (ε_N > 0): fracture.**
//! - ε_T = √(ε_M² + ε_L²), effective strain ε = √(ε_N² + α ε_T²), coupling angle
//!   tan ω = ε_N / (√α ε_T), ω ∈ (0, π/2], all of total strains.
//! - Effective stress incrementally elastic, σ = min(σ_bt, max(0, σ_old + E0 (ε − ε_old)))
//!   with σ_old = √(σ_N² + (σ_M² + σ_L²)/α) and ε_old of the last update (unloading and
//!   reloading with slope E0); σ_N = σ ε_N/ε, σ_M = α σ ε_M/ε, σ_L = α σ ε_L/ε.
//! - Strength σ0(ω) = σ_t [−sin ω + √(sin²ω + 4α cos²ω / r²)] / (2α cos²ω / r²),
//!   r = σ_s/σ_t (evaluated as the equal 2σ_t / [sin ω + √(sin²ω + 4α cos²ω / r²)], which does
//!   not cancel as ω → π/2): σ0(π/2) = σ_t, √α σ0(0) = σ_s.
//! - Softening modulus H0(ω) = H_s/α + (H_t − H_s/α)(2ω/π)^n_t, H_s = r_s E0,
//!   H_t = 2E0/(l_t/ℓ − 1), l_t = 2E0 G_t/σ_t².
//! - Long facets (ℓ ≥ χ l_t, χ = 0.99): σ_t ← σ_t √(χ l_t/ℓ) and H_t = 2E0 χ/(1 − χ), so the
//!   energy per unit area in pure tension stays G_t.
//! - Boundary σ_bt = σ0 exp(−H0 ⟨ε_max − σ0/E0⟩/σ0), ε_max = √(ε_Nmax² + α ε_Tmax²) with
//!   ε_Nmax, ε_Tmax the largest ε_N and ε_T of the whole history (both branches).
//! - Optional (`k_t` > 0, the VUMAT's tensile unloading parameter): σ_bt = 0 while
//!   ε ≤ k_t (ε_max − σ_bt/E0). The paper has k_t = 0.
//!
//! **Compression (ε_N ≤ 0): pore collapse and friction.**
//! - ε_D = ε_N − ε_V, ε_DV = ε_V + β ε_D, ε_c0 = σ_c0/E0, ε_c1 = κ_c0 ε_c0.
//! - σ_bc = σ_c0 for −ε_DV ≤ ε_c0; σ_c0 + H_c (−ε_DV − ε_c0) for ε_c0 < −ε_DV ≤ ε_c1;
//!   σ_c1 exp(H_c (−ε_DV − ε_c1)/σ_c1) beyond, σ_c1 = σ_c0 + H_c (ε_c1 − ε_c0) (exponent
//!   capped at 300 so the boundary stays finite).
//! - H_c = H_c1 + (H_c0 − H_c1)/(1 + κ_c2 ⟨r_DV − κ_c1⟩), H_c0 = h_c0 E0, H_c1 = κ_c3 E0
//!   (the paper: κ_c3 = 0); r_DV = ε_D/ε_V (the paper, `r_dv: Paper`) or
//!   |ε_D|/(ε_V0 + ⟨−ε_V⟩), ε_V0 = 0.1 ε_c0 (`r_dv: Regularised`, the VUMAT and jax-ldpm).
//! - σ_N = max(−σ_bc, min(0, σ_N,old + E_c (ε_N − ε_N,old))), E_c = E0, or E_d = ρ_d E0
//!   (`densification_ratio`, the VUMAT's) once σ_N,old < −σ_c0; the paper: ρ_d = 1.
//! - Friction: σ_bs = c + (μ0 − μ∞) σ_N0 − μ∞ σ_N − (μ0 − μ∞) σ_N0 exp(σ_N/σ_N0), cohesion
//!   c = σ_s (the paper, `cohesion: Constant`) or σ_s exp(−H_s ⟨ε_max/√α − σ_s/(α E0)⟩/σ_s)
//!   (`cohesion: Softened`, the VUMAT and jax-ldpm; the same when r_s = 0); trial
//!   σ_T* = σ_T,old + E_T Δε_T, radial return σ_T = σ_T* min(1, σ_bs/|σ_T*|).
//!
//! **Energy.** ψ = σ_N²/(2E0) + (σ_M² + σ_L²)/(2αE0) (with E_d ≠ E0, the part of σ_N beyond
//! σ_c0 in compression over E_d): the energy the incremental law gives back on elastic
//! unloading, so the ledger's dissipation W − ψ is the fracture + friction + compaction energy.
//! In pure tension to full separation it equals G_t per unit facet area for every ℓ.
//!
//! **History** (6 `f64` per facet): `[ε_N, ε_M, ε_L, ε_Nmax, ε_Tmax, D]`: the strains of the
//! last update, the strain maxima and, for output only, the damage D = max over the history
//! of 1 − σ_bt/(E0 ε_max) (0 intact, 1 fully separated). The tractions of the last update,
//! the other half of the incremental state, are the engine's: [`FacetPoint::previous_stress`]
//! (the domain's `sigma`, not stored twice). Rate effects are not included.

use ldpm_engine::material::{ElasticModuli, FacetPoint, LongFacets, Material};
use std::f64::consts::FRAC_PI_2;

/// Facets whose boundaries [`Material::stress_block`] evaluates together, one loop per step.
const LATER: usize = 16;

/// What the tension branch of an update hands from [`DamageLattice::front`] to
/// [`DamageLattice::tension_boundary`].
#[derive(Clone, Copy, Debug)]
struct Tension {
    /// ε_T = √(ε_M² + ε_L²) [-].
    et: f64,
    /// Effective strain ε [-].
    eps: f64,
    /// ε_max of the history, this update included [-].
    emax: f64,
    /// Trial effective stress σ_old + E0 (ε − ε_old), at least 0 [Pa].
    trial: f64,
    /// Tensile strength σ_t' of the facet [Pa].
    st: f64,
    /// ℓ < χ l_t: the unreduced strength.
    short: bool,
}

/// The outcome of [`DamageLattice::front`].
enum Front {
    /// The traction: the update is complete.
    Done([f64; 3]),
    /// A tension update that needs its boundary.
    Tension(Tension),
}

/// Long-facet threshold χ: facets with ℓ ≥ χ l_t get the strength reduction σ_t √(χ l_t/ℓ).
pub const CHI: f64 = 0.99;

/// History layout (indices into the per-facet record).
/// The tractions of the last update are not here: the law reads them from
/// [`FacetPoint::previous_stress`].
pub mod hist {
    /// Normal strain ε_N of the last update [-].
    pub const EPS_N: usize = 0;
    /// Shear strain ε_M of the last update [-].
    pub const EPS_M: usize = 1;
    /// Shear strain ε_L of the last update [-].
    pub const EPS_L: usize = 2;
    /// Largest normal strain ε_N of the history [-].
    pub const EN_MAX: usize = 3;
    /// Largest shear strain magnitude ε_T of the history [-].
    pub const ET_MAX: usize = 4;
    /// Damage for output: max over the history of 1 − σ_bt/(E0 ε_max) [-].
    pub const DAMAGE: usize = 5;
    /// Number of history values.
    pub const LEN: usize = 6;
}

/// Deviatoric-to-volumetric strain ratio r_DV of the compressive hardening modulus H_c.
#[derive(Clone, Copy, Debug, Default, serde::Deserialize, PartialEq, Eq)]
pub enum DeviatoricRatio {
    /// r_DV = ε_D/ε_V (Cusatis et al. 2011, Part I).
    #[default]
    Paper,
    /// r_DV = |ε_D|/(ε_V0 + ⟨−ε_V⟩), ε_V0 = 0.1 σ_c0/E0: the Abaqus VUMAT's, used by jax-ldpm.
    Regularised,
}

/// Cohesion c of the friction boundary σ_bs in compression–shear.
#[derive(Clone, Copy, Debug, Default, serde::Deserialize, PartialEq, Eq)]
pub enum Cohesion {
    /// c = σ_s (Cusatis et al. 2011, Part I).
    #[default]
    Constant,
    /// c = σ_s exp(−H_s ⟨ε_max/√α − σ_s/(α E0)⟩/σ_s): softened by the shear history with
    /// H_s = r_s E0 (the Abaqus VUMAT's, used by jax-ldpm; equal to `Constant` when r_s = 0).
    Softened,
}

ldpm_engine::plugin_params! {
    /// Parameters of the LDPM fracture law; defaults are the concrete set of DESIGN §5 and the
    /// formulas of Cusatis et al. (2011); `k_t`, `densification_ratio`, `kappa_c3`, `r_dv` and
    /// `cohesion` select the variants of the Abaqus VUMAT / jax-ldpm.
    #[summary = "LDPM fracture law (Cusatis et al. 2011): tension-shear softening regularised by l_t, pore collapse, friction"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct DamageLattice {
        /// normal modulus E0 (E_N = E0)
        pub e0: f64 = 60.273e9, unit "Pa";
        /// tangential/normal stiffness ratio alpha (E_T = alpha E0)
        pub alpha: f64 = 0.25, unit "-";
        /// meso-scale tensile strength sigma_t
        pub sigma_t: f64 = 3.44e6, unit "Pa";
        /// shear/tensile strength ratio sigma_s/sigma_t
        pub r_st: f64 = 2.6, unit "-";
        /// softening exponent n_t of H0(omega)
        pub n_t: f64 = 0.4, unit "-";
        /// tensile characteristic length l_t = 2 E0 G_t / sigma_t^2
        pub l_t: f64 = 0.12, unit "m";
        /// shear softening modulus ratio H_s/E0
        pub r_s: f64 = 0.0, unit "-";
        /// tensile unloading parameter k_t (0: the paper's elastic unloading; the VUMAT's
        /// sigma_bt = 0 while eps <= k_t (eps_max - sigma_bt/E0))
        pub k_t: f64 = 0.0, unit "-";
        /// compressive yielding stress sigma_c0
        pub sigma_c0: f64 = 150e6, unit "Pa";
        /// initial compressive hardening modulus ratio H_c0/E0
        pub h_c0: f64 = 0.4, unit "-";
        /// transitional strain ratio eps_c1/eps_c0
        pub kappa_c0: f64 = 2.0, unit "-";
        /// deviatoric strain threshold ratio of H_c(r_DV)
        pub kappa_c1: f64 = 1.0, unit "-";
        /// deviatoric damage parameter of H_c(r_DV)
        pub kappa_c2: f64 = 5.0, unit "-";
        /// final compressive hardening modulus ratio H_c1/E0 (0 in the paper; the VUMAT's)
        pub kappa_c3: f64 = 0.0, unit "-";
        /// deviatoric-to-volumetric ratio r_DV of H_c: Paper (eps_D/eps_V) or Regularised
        /// (|eps_D|/(eps_V0 + <-eps_V>), the VUMAT's)
        pub r_dv: DeviatoricRatio = Paper, unit "-";
        /// volumetric-deviatoric coupling in eps_DV = eps_V + beta eps_D
        pub beta: f64 = 0.0, unit "-";
        /// densified unloading modulus ratio E_d/E0 once sigma_N < -sigma_c0 (1 in the
        /// paper; the VUMAT's)
        pub densification_ratio: f64 = 1.0, unit "-";
        /// initial internal friction coefficient mu0
        pub mu0: f64 = 0.4, unit "-";
        /// asymptotic internal friction coefficient mu_inf
        pub mu_inf: f64 = 0.0, unit "-";
        /// transitional normal stress sigma_N0 of the friction law
        pub sigma_n0: f64 = 600e6, unit "Pa";
        /// cohesion of the friction law: Constant (sigma_s, the paper) or Softened (by the
        /// shear history through H_s, the VUMAT's)
        pub cohesion: Cohesion = Constant, unit "-";
        /// mass density of the particles
        pub density: f64 = 2338.0, unit "kg/m^3";
    }
}

impl DamageLattice {
    /// Physical ranges of every parameter ([`ldpm_engine::validate`]); the message names the
    /// field and its unit. E0 in [1, 1e15] Pa; stresses (σ_t, σ_c0, σ_N0) in [1e-3, 1e15] Pa;
    /// l_t in [1e-9, 1e6] m; ρ in [1e-3, 1e6] kg/m³; ratios, exponents and friction
    /// coefficients in [0, 1e6] (α, r_st and E_d/E0 at least 1e-6: the law divides by them;
    /// κ_c0 at least 1; μ_∞ ≤ μ0); and α E0 at most 1e15 Pa.
    fn check(&self) -> Result<(), String> {
        use ldpm_engine::validate::{
            value, DENSITY, LENGTH, MODULUS, POSITIVE_RATIO, RATIO, STRESS,
        };
        value("e0", self.e0, &MODULUS)?;
        value("alpha", self.alpha, &POSITIVE_RATIO)?;
        value("sigma_t", self.sigma_t, &STRESS)?;
        value("r_st", self.r_st, &POSITIVE_RATIO)?;
        value("n_t", self.n_t, &RATIO)?;
        value("l_t", self.l_t, &LENGTH)?;
        value("r_s", self.r_s, &RATIO)?;
        value("k_t", self.k_t, &RATIO)?;
        value("sigma_c0", self.sigma_c0, &STRESS)?;
        value("h_c0", self.h_c0, &RATIO)?;
        if self.kappa_c0.is_nan() || self.kappa_c0 < 1.0 {
            return Err(format!("kappa_c0 must be >= 1, got {}", self.kappa_c0));
        }
        value("kappa_c0", self.kappa_c0, &RATIO)?;
        value("kappa_c1", self.kappa_c1, &RATIO)?;
        value("kappa_c2", self.kappa_c2, &RATIO)?;
        value("kappa_c3", self.kappa_c3, &RATIO)?;
        value("beta", self.beta, &RATIO)?;
        value(
            "densification_ratio",
            self.densification_ratio,
            &POSITIVE_RATIO,
        )?;
        value("mu0", self.mu0, &RATIO)?;
        value("mu_inf", self.mu_inf, &RATIO)?;
        if self.mu_inf > self.mu0 {
            return Err(format!(
                "mu_inf must not exceed mu0, got {} > {}",
                self.mu_inf, self.mu0
            ));
        }
        value("sigma_n0", self.sigma_n0, &STRESS)?;
        value("density", self.density, &DENSITY)?;
        ldpm_engine::validate::moduli(self)
    }
}

impl DamageLattice {
    /// The variants of the Abaqus VUMAT that jax-ldpm runs, on top of `self`: r_DV
    /// regularised, the friction cohesion softened by H_s (and `kappa_c3`, `k_t`,
    /// `densification_ratio` as given: the VUMAT's defaults are 0.1, 0 and 1).
    pub fn with_vumat_variants(self) -> Self {
        DamageLattice {
            r_dv: DeviatoricRatio::Regularised,
            cohesion: Cohesion::Softened,
            ..self
        }
    }

    /// Fracture energy in pure tension G_t = l_t σ_t²/(2E0) [J/m²].
    pub fn fracture_energy(&self) -> f64 {
        self.l_t * self.sigma_t * self.sigma_t / (2.0 * self.e0)
    }

    /// Tensile strength σ_t' [Pa] and tensile softening modulus H_t [Pa] of a facet of length
    /// `length` [m], with the long-facet strength reduction.
    #[inline(always)]
    pub fn tensile_strength_and_modulus(&self, length: f64) -> (f64, f64) {
        if length < CHI * self.l_t {
            (self.sigma_t, 2.0 * self.e0 / (self.l_t / length - 1.0))
        } else {
            (
                self.sigma_t * (CHI * self.l_t / length).sqrt(),
                2.0 * self.e0 * CHI / (1.0 - CHI),
            )
        }
    }

    /// Effective-stress strength σ0(ω) [Pa] for the (possibly reduced) tensile strength `st`.
    #[inline(always)]
    pub fn strength(&self, omega: f64, st: f64) -> f64 {
        let (s, c) = omega.sin_cos();
        let r = self.r_st * self.sigma_t / st; // σ_s / σ_t' (σ_s is not reduced)
        2.0 * st / (s + (s * s + 4.0 * self.alpha * c * c / (r * r)).sqrt())
    }

    /// Tension–shear boundary σ_bt(ε_max, ω) [Pa] for strength `st` and modulus `ht`.
    #[inline(always)]
    pub fn boundary(&self, eps_max: f64, omega: f64, st: f64, ht: f64) -> f64 {
        let s0 = self.strength(omega, st);
        let over = eps_max - s0 / self.e0;
        if over > 0.0 {
            self.softened(s0, over, self.angle_power(omega), ht)
        } else {
            s0
        }
    }

    /// (2ω/π)^n_t, the angle factor of the softening modulus H0(ω).
    #[inline(always)]
    fn angle_power(&self, omega: f64) -> f64 {
        (omega / FRAC_PI_2).powf(self.n_t)
    }

    /// σ_bt = σ0 exp(−H0 over/σ0) for over = ε_max − σ0/E0 > 0, H0 = H_s/α + (H_t − H_s/α) `pw`
    /// with `pw` = [`DamageLattice::angle_power`] and `ht` = H_t.
    #[inline(always)]
    fn softened(&self, s0: f64, over: f64, pw: f64, ht: f64) -> f64 {
        let hs = self.r_s * self.e0 / self.alpha;
        let h0 = hs + (ht - hs) * pw;
        s0 * (-h0 * over / s0).exp()
    }

    /// The smallest strength over all coupling angles, min_ω σ0(ω) [Pa], for the tensile
    /// strength `st`. With σ0 = 2σ_t'/f(ω), f = sin ω + √(c + (1 − c) sin²ω) and
    /// c = 4α/r², r = σ_s/σ_t': f is largest at sin ω = 1 (f = 2) for c ≤ 2, and at
    /// sin²ω = 1/(c − 1) (f = c/√(c − 1)) beyond.
    #[inline(always)]
    pub fn weakest_strength(&self, st: f64) -> f64 {
        let r = self.r_st * self.sigma_t / st;
        let c = 4.0 * self.alpha / (r * r);
        if c <= 2.0 {
            st
        } else {
            2.0 * st * (c - 1.0).sqrt() / c
        }
    }

    /// The law with every shortcut off: each branch evaluates its boundaries in full.
    /// [`Material::stress`] takes shortcuts that skip only computations whose result is
    /// provably not used (an elastic facet far enough inside every boundary) and must give
    /// the same bits; this is the reference the tests compare it with.
    pub fn stress_without_shortcuts(&self, p: &FacetPoint, h: &mut [f64]) -> [f64; 3] {
        self.update::<false>(p, h)
    }

    /// One update of the law; `SHORTCUTS` enables the elastic shortcuts.
    #[inline(always)]
    fn update<const SHORTCUTS: bool>(&self, p: &FacetPoint, h: &mut [f64]) -> [f64; 3] {
        match self.front::<SHORTCUTS>(p, h) {
            Front::Done(s) => s,
            Front::Tension(t) => self.tension_boundary(p, h, t),
        }
    }

    /// An update up to the tension branch's boundary: the whole update, or what
    /// [`DamageLattice::tension_boundary`] needs to finish it (ω, σ_bt, D). The history's
    /// strains and maxima are updated here; the damage there.
    #[inline(always)]
    fn front<const SHORTCUTS: bool>(&self, p: &FacetPoint, h: &mut [f64]) -> Front {
        let h: &mut [f64; hist::LEN] = h.try_into().expect("DamageLattice history has 6 values");
        let [en, em, el] = p.strain;
        let (e0, alpha) = (self.e0, self.alpha);
        let et_mod = alpha * e0;
        let et = (em * em + el * el).sqrt();
        let en_max = h[hist::EN_MAX].max(en);
        let et_max = h[hist::ET_MAX].max(et);
        h[hist::EN_MAX] = en_max;
        h[hist::ET_MAX] = et_max;
        // ε_max² (its square root only where it is used: the tension boundary and a softened
        // cohesion).
        let emax_sq = en_max * en_max + alpha * et_max * et_max;
        // The traction of the last update (zero before the first), kept by the engine.
        let [sn0, sm0, sl0] = p.previous_stress;
        let [en0, em0, el0] = [h[hist::EPS_N], h[hist::EPS_M], h[hist::EPS_L]];
        let s = if en > 0.0 {
            // Tension–shear: incremental effective stress under the softening boundary.
            let eps = (en * en + alpha * et * et).sqrt();
            // ε_N > 0 with ε = 0: both squares underflowed (strains below about 1e-162, as at
            // the front of a wave or in an interface operator's probe), and σ/ε below would be
            // 0/0. The same norm scaled by its larger term (only on this path: every other
            // facet keeps its bits).
            let eps = if eps > 0.0 {
                eps
            } else {
                let big = en.max(alpha.sqrt() * et);
                let (a, b) = (en / big, alpha.sqrt() * et / big);
                big * (a * a + b * b).sqrt()
            };
            let eps_old = (en0 * en0 + alpha * (em0 * em0 + el0 * el0)).sqrt();
            let sig_old = (sn0 * sn0 + (sm0 * sm0 + sl0 * sl0) / alpha).sqrt();
            let trial = (sig_old + e0 * (eps - eps_old)).max(0.0);
            // A short facet (ℓ < χ l_t, nearly all) has the unreduced strength σ_t: its
            // derived constants (the weakest strength, σ_s/σ_t in σ0(ω)) are the same for
            // every facet and computed once per chunk once this is inlined into the facet
            // loop; the same expressions as `tensile_strength_and_modulus`, so the same bits.
            let short = p.length < CHI * self.l_t;
            let st = if short {
                self.sigma_t
            } else {
                self.tensile_strength_and_modulus(p.length).0
            };
            // Shortcut: E0 ε_max and the trial stress below the weakest strength (with a
            // margin far above the rounding of σ0(ω)) mean ⟨ε_max − σ0/E0⟩ = 0, so
            // σ_bt = σ0(ω) is above the trial for every ω and 1 − σ_bt/(E0 ε_max) < 0 leaves
            // D as it is: ω and the boundary are not needed.
            let lim = if short {
                (1.0 - 1e-9) * self.weakest_strength(self.sigma_t)
            } else {
                (1.0 - 1e-9) * self.weakest_strength(st)
            };
            // E0 ε_max ≤ lim tested on the square, with a relative margin of 1e-12 (far above
            // the rounding of the square root and the products): a facet at the margin takes
            // the full update, which gives the bits of the shortcut.
            let lim_e = lim / e0;
            if SHORTCUTS && emax_sq <= lim_e * lim_e * (1.0 - 1e-12) && trial <= lim {
                let f = trial / eps;
                [f * en, alpha * f * em, alpha * f * el]
            } else {
                h[hist::EPS_N] = en;
                h[hist::EPS_M] = em;
                h[hist::EPS_L] = el;
                return Front::Tension(Tension {
                    et,
                    eps,
                    emax: emax_sq.sqrt(),
                    trial,
                    st,
                    short,
                });
            }
        } else {
            // Compression: pore collapse and friction, both incremental.
            let ec = if sn0 < -self.sigma_c0 {
                self.densification_ratio * e0
            } else {
                e0
            };
            let mut sn = (sn0 + ec * (en - en0)).min(0.0);
            // Shortcut: σ_bc ≥ σ_c0 always (H_c ≥ 0), so a trial σ_N ≥ −σ_c0 needs no cap.
            if !(SHORTCUTS && sn >= -self.sigma_c0) {
                sn = sn.max(-self.compressive_boundary(en, p.volumetric_strain));
            }
            let cohesion = match self.cohesion {
                // σ_s, as `cohesion` computes it: ε_max is not needed.
                Cohesion::Constant => self.r_st * self.sigma_t,
                Cohesion::Softened => self.cohesion(emax_sq.sqrt()),
            };
            let mut sm = sm0 + et_mod * (em - em0);
            let mut sl = sl0 + et_mod * (el - el0);
            let mag = (sm * sm + sl * sl).sqrt();
            // Shortcut: for σ_N ≤ 0 the friction boundary is at least the cohesion; a shear
            // traction below it (by more than the rounding of σ_bs) needs no return.
            let dmu = self.mu0 - self.mu_inf;
            let slack = 1e-9 * (cohesion + dmu * self.sigma_n0 - self.mu_inf * sn);
            if !(SHORTCUTS && mag <= cohesion - slack) {
                let bound = self.friction_boundary(sn, cohesion);
                if mag > bound {
                    let f = bound / mag;
                    sm *= f;
                    sl *= f;
                }
            }
            [sn, sm, sl]
        };
        h[hist::EPS_N] = en;
        h[hist::EPS_M] = em;
        h[hist::EPS_L] = el;
        Front::Done(s)
    }

    /// The rest of a tension update past the elastic shortcut ([`DamageLattice::front`]):
    /// ω, the boundary σ_bt, the damage, the traction.
    #[inline(always)]
    fn tension_boundary(&self, p: &FacetPoint, h: &mut [f64], t: Tension) -> [f64; 3] {
        let Tension {
            et,
            emax,
            st,
            short,
            ..
        } = t;
        let ht = self.tensile_strength_and_modulus(p.length).1;
        let omega = p.strain[0].atan2(self.alpha.sqrt() * et);
        let sb = if short {
            self.boundary(emax, omega, self.sigma_t, ht)
        } else {
            self.boundary(emax, omega, st, ht)
        };
        self.traction_at(p, h, t, sb)
    }

    /// The steps of [`DamageLattice::tension_boundary`] and [`DamageLattice::boundary`] for
    /// the facets `later` (index into `points`, `history`, `out`; at most [`LATER`]), one loop
    /// per step: ω and H_t, σ0(ω) and ⟨ε_max − σ0/E0⟩, the angle factor, σ_bt with the damage
    /// and the traction.
    #[inline(always)]
    fn boundaries(
        &self,
        points: &[FacetPoint],
        history: &mut [f64],
        out: &mut [[f64; 3]],
        later: &[(usize, Tension)],
    ) {
        let (mut omega, mut ht, mut s0, mut over, mut pw) = (
            [0.0; LATER],
            [0.0; LATER],
            [0.0; LATER],
            [0.0; LATER],
            [0.0; LATER],
        );
        let n = later.len().min(LATER);
        let later = &later[..n];
        for (i, &(k, t)) in later.iter().enumerate() {
            ht[i] = self.tensile_strength_and_modulus(points[k].length).1;
            omega[i] = points[k].strain[0].atan2(self.alpha.sqrt() * t.et);
        }
        for (i, &(_, t)) in later.iter().enumerate() {
            s0[i] = if t.short {
                self.strength(omega[i], self.sigma_t)
            } else {
                self.strength(omega[i], t.st)
            };
            over[i] = t.emax - s0[i] / self.e0;
        }
        for i in 0..n {
            if over[i] > 0.0 {
                pw[i] = self.angle_power(omega[i]);
            }
        }
        for (i, &(k, t)) in later.iter().enumerate() {
            let sb = if over[i] > 0.0 {
                self.softened(s0[i], over[i], pw[i], ht[i])
            } else {
                s0[i]
            };
            let h = &mut history[k * hist::LEN..(k + 1) * hist::LEN];
            out[k] = self.traction_at(&points[k], h, t, sb);
        }
    }

    /// The end of a tension update with its boundary σ_bt = `sb`: the damage, the k_t
    /// unloading, the traction.
    #[inline(always)]
    fn traction_at(&self, p: &FacetPoint, h: &mut [f64], t: Tension, sb: f64) -> [f64; 3] {
        let Tension {
            eps, emax, trial, ..
        } = t;
        let [en, em, el] = p.strain;
        let (e0, alpha) = (self.e0, self.alpha);
        h[hist::DAMAGE] = h[hist::DAMAGE].max((1.0 - sb / (e0 * emax)).clamp(0.0, 1.0));
        // k_t = 0 (the paper): ε > 0 always holds in tension, no division needed.
        let sb = if (self.k_t == 0.0 && eps > 0.0) || eps > self.k_t * (emax - sb / e0) {
            sb
        } else {
            0.0
        };
        let sig = sb.min(trial);
        let f = sig / eps;
        [f * en, alpha * f * em, alpha * f * el]
    }

    /// Cohesion c [Pa] of the friction boundary for the history's ε_max (see [`Cohesion`]).
    #[inline(always)]
    pub fn cohesion(&self, eps_max: f64) -> f64 {
        let ss = self.r_st * self.sigma_t;
        match self.cohesion {
            Cohesion::Constant => ss,
            Cohesion::Softened => {
                let over = eps_max / self.alpha.sqrt() - ss / (self.alpha * self.e0);
                if over > 0.0 {
                    ss * (-self.r_s * self.e0 * over / ss).exp()
                } else {
                    ss
                }
            }
        }
    }

    /// Compressive hardening modulus H_c [Pa] for the deviatoric strain `eps_d` and the
    /// volumetric strain `eps_v` (see [`DeviatoricRatio`]).
    #[inline(always)]
    pub fn hardening_modulus(&self, eps_d: f64, eps_v: f64) -> f64 {
        let rdv = match self.r_dv {
            DeviatoricRatio::Paper => eps_d / eps_v,
            DeviatoricRatio::Regularised => {
                eps_d.abs() / (0.1 * self.sigma_c0 / self.e0 + (-eps_v).max(0.0))
            }
        };
        let hc0 = self.h_c0 * self.e0;
        let hc1 = self.kappa_c3 * self.e0;
        // κ_c2 = 0 takes no ratio into account (even an infinite one, ε_V = 0).
        let t = if self.kappa_c2 > 0.0 {
            self.kappa_c2 * (rdv - self.kappa_c1).max(0.0)
        } else {
            0.0
        };
        hc1 + (hc0 - hc1) / (1.0 + t)
    }

    /// Compressive boundary σ_bc(ε_N, ε_V) > 0 [Pa].
    #[inline(always)]
    pub fn compressive_boundary(&self, eps_n: f64, eps_v: f64) -> f64 {
        let ec0 = self.sigma_c0 / self.e0;
        let ec1 = self.kappa_c0 * ec0;
        let ed = eps_n - eps_v;
        let x = -(eps_v + self.beta * ed);
        if x <= ec0 {
            return self.sigma_c0;
        }
        let hc = self.hardening_modulus(ed, eps_v);
        if x <= ec1 {
            self.sigma_c0 + hc * (x - ec0)
        } else {
            let s1 = self.sigma_c0 + hc * (ec1 - ec0);
            s1 * (hc * (x - ec1) / s1).min(300.0).exp()
        }
    }

    /// Friction boundary σ_bs(σ_N) [Pa] for σ_N ≤ 0 with cohesion `c` [Pa].
    #[inline(always)]
    pub fn friction_boundary(&self, sigma_n: f64, c: f64) -> f64 {
        let dmu = self.mu0 - self.mu_inf;
        c + dmu * self.sigma_n0
            - self.mu_inf * sigma_n
            - dmu * self.sigma_n0 * (sigma_n / self.sigma_n0).exp()
    }
}

impl Material for DamageLattice {
    fn elastic_moduli(&self) -> ElasticModuli {
        ElasticModuli {
            normal: self.e0,
            tangential: self.alpha * self.e0,
        }
    }
    fn density(&self) -> f64 {
        self.density
    }
    fn history_len(&self) -> usize {
        hist::LEN
    }
    fn init_history(&self, _length: f64, h: &mut [f64]) {
        h.fill(0.0);
    }
    fn uses_volumetric_strain(&self) -> bool {
        true
    }
    fn long_facets(&self) -> Option<LongFacets> {
        Some(LongFacets {
            threshold: CHI * self.l_t,
            strength: self.sigma_t,
            name: "0.99 l_t",
        })
    }

    /// Inlined into the force kernel's facet loop (it was a call per facet): the
    /// parameters' derived constants (√α, the strengths of short facets, …) are then
    /// computed once per chunk, not once per facet. Same operations, same bits.
    #[inline(always)]
    fn stress(&self, p: &FacetPoint, h: &mut [f64]) -> [f64; 3] {
        self.update::<true>(p, h)
    }

    fn stress_in_blocks(&self) -> bool {
        true
    }

    /// The block in loops of one kind each: every facet up to its tension boundary (all of
    /// the update for the facets that take a shortcut or are in compression), then, for the
    /// facets that need a boundary, ω (atan2), σ0(ω) (sin/cos), the angle factor (pow) and
    /// σ_bt (exp) with the damage and the traction, each in a loop of its own: the facets of
    /// a loop are independent, so the processor overlaps them, where one facet's chain
    /// atan2 → sin/cos → pow → exp is serial. Each facet gets the operations of
    /// [`Material::stress`] in the same order: the same bits (`tests/shortcuts.rs`).
    #[inline(always)]
    fn stress_block(&self, points: &[FacetPoint], history: &mut [f64], out: &mut [[f64; 3]]) {
        let blank = Tension {
            et: 0.0,
            eps: 0.0,
            emax: 0.0,
            trial: 0.0,
            st: 0.0,
            short: true,
        };
        // The facets waiting for their boundary, in batches of LATER.
        let mut later = [(0usize, blank); LATER];
        let mut n = 0;
        for (k, p) in points.iter().enumerate() {
            let h = &mut history[k * hist::LEN..(k + 1) * hist::LEN];
            match self.front::<true>(p, h) {
                Front::Done(s) => out[k] = s,
                Front::Tension(t) => {
                    later[n] = (k, t);
                    n += 1;
                    if n == LATER {
                        self.boundaries(points, history, out, &later);
                        n = 0;
                    }
                }
            }
        }
        self.boundaries(points, history, out, &later[..n]);
    }

    /// σ_N²/(2E0) + (σ_M² + σ_L²)/(2αE0); with a densified modulus E_d the part of a
    /// compressive σ_N beyond σ_c0 is given back with E_d: (σ_N² − σ_c0²)/(2E_d).
    fn stored_energy_density(&self, _strain: [f64; 3], stress: [f64; 3], _h: &[f64]) -> f64 {
        let [sn, sm, sl] = stress;
        let normal = if sn < -self.sigma_c0 && self.densification_ratio != 1.0 {
            let sc = self.sigma_c0;
            sc * sc / (2.0 * self.e0)
                + (sn * sn - sc * sc) / (2.0 * self.densification_ratio * self.e0)
        } else {
            sn * sn / (2.0 * self.e0)
        };
        normal + (sm * sm + sl * sl) / (2.0 * self.alpha * self.e0)
    }

    fn damage(&self, h: &[f64]) -> f64 {
        h[hist::DAMAGE].clamp(0.0, 1.0)
    }

    /// ℓ √(⟨w_N⟩² + w_M² + w_L²) with w = ε − σ/E the inelastic strain (E_N = E0,
    /// E_T = α E0): crack opening and slip, not compaction.
    fn crack_opening(&self, p: &FacetPoint, s: [f64; 3], _h: &[f64]) -> f64 {
        let wn = (p.strain[0] - s[0] / self.e0).max(0.0);
        let et = self.alpha * self.e0;
        let wm = p.strain[1] - s[1] / et;
        let wl = p.strain[2] - s[2] / et;
        p.length * (wn * wn + wm * wm + wl * wl).sqrt()
    }
}

ldpm_engine::register_material!("DamageLattice", DamageLattice);

#[cfg(test)]
mod tests {
    use super::*;

    /// A field of the law, by mutable reference.
    type Field = fn(&mut DamageLattice) -> &mut f64;

    /// Every scalar field: (name, accessor).
    fn fields() -> Vec<(&'static str, Field)> {
        vec![
            ("e0", |d| &mut d.e0),
            ("alpha", |d| &mut d.alpha),
            ("sigma_t", |d| &mut d.sigma_t),
            ("r_st", |d| &mut d.r_st),
            ("n_t", |d| &mut d.n_t),
            ("l_t", |d| &mut d.l_t),
            ("r_s", |d| &mut d.r_s),
            ("k_t", |d| &mut d.k_t),
            ("sigma_c0", |d| &mut d.sigma_c0),
            ("h_c0", |d| &mut d.h_c0),
            ("kappa_c0", |d| &mut d.kappa_c0),
            ("kappa_c1", |d| &mut d.kappa_c1),
            ("kappa_c2", |d| &mut d.kappa_c2),
            ("kappa_c3", |d| &mut d.kappa_c3),
            ("beta", |d| &mut d.beta),
            ("densification_ratio", |d| &mut d.densification_ratio),
            ("mu0", |d| &mut d.mu0),
            ("mu_inf", |d| &mut d.mu_inf),
            ("sigma_n0", |d| &mut d.sigma_n0),
            ("density", |d| &mut d.density),
        ]
    }

    #[test]
    fn the_defaults_are_accepted() {
        assert_eq!(DamageLattice::default().check(), Ok(()));
    }

    #[test]
    fn every_unrepresentable_value_is_refused_naming_its_field() {
        for (name, field) in fields() {
            for v in [
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                1e308,
                -1e308,
                -1.0,
            ] {
                let mut d = DamageLattice::default();
                *field(&mut d) = v;
                let e = d.check().unwrap_err();
                assert!(e.starts_with(&format!("{name} must ")), "{name} = {v}: {e}");
            }
            for v in [1e-320, 0.0] {
                let mut d = DamageLattice::default();
                *field(&mut d) = v;
                let r = d.check();
                // 0 is meaningful for exponents, hardening and friction ratios (mu0 = 0 with
                // the default mu_inf = 0); never for moduli, stresses, lengths, densities or
                // the ratios the law divides by.
                let may_vanish = matches!(
                    name,
                    "n_t"
                        | "r_s"
                        | "k_t"
                        | "h_c0"
                        | "kappa_c1"
                        | "kappa_c2"
                        | "kappa_c3"
                        | "beta"
                        | "mu0"
                        | "mu_inf"
                );
                assert_eq!(r.is_ok(), may_vanish, "{name} = {v}: {r:?}");
                if let Err(e) = r {
                    assert!(e.starts_with(&format!("{name} must be ")), "{name}: {e}");
                }
            }
        }
    }

    #[test]
    fn a_stiffness_ratio_that_overflows_the_shear_modulus_is_refused() {
        let d = DamageLattice {
            e0: 1e15,
            alpha: 2.0,
            ..DamageLattice::default()
        };
        assert_eq!(
            d.check().unwrap_err(),
            "its tangential facet modulus must be at most 1e15 Pa (a thousand times diamond's 1.2e12 Pa; a wrong unit?), got 2e15 (derived from its parameters)"
        );
    }
}
