//! Subdomain splitters: which facets run with the short step Δt (subdomain S) and which with
//! the long step mΔt (subdomain L) of a multi-time-step integrator (DESIGN §6).
//!
//! - "Single": one subdomain; every facet in L (GC then equals central difference).
//! - "Region": facets whose centroid lies in a shape go to S
//!   (`Region(shape: Box(min: (0, 0, 0.05), max: (0.03, 0.03, 0.1)))`).
//! - "ByStableStep": facets with a particle whose guaranteed local stable step is below a
//!   threshold go to S (`ByStableStep(threshold: 2e-7)`); suggests the ratio m. Without a
//!   threshold, automatic levels: every particle on the coarsest level whose step is within
//!   `safety` of its local stable step, the ratios fixed (`ByStableStep(ratio: 2)`) or chosen
//!   to maximise the ideal speedup (`ByStableStep()`, `ByStableStep(levels: 3)`).
//! - "Zones": any number of levels by shape: a facet whose centroid lies in zone k (the first
//!   that holds it) runs on level k, the rest on the coarsest level
//!   (`Zones(zones: [Sphere(...), Box(...)])` gives three levels).
//! - "ByMaterial": facets of the named materials go to S (`ByMaterial(materials: ["Polymer"])`,
//!   or by position in the scene's material list, `ByMaterial(indices: [1])`).
//!
//! A splitter returns plain data, a [`SplitPlan`] (level 0 = S, level 1 = L for the two-level
//! splitters here, one level for "Single", any number for "Zones" and automatic levels); [`validate`] checks it (one level per facet,
//! interface = particles touched by more than one level, every particle on a level) and every
//! splitter here runs it before returning.

use ldpm_engine::mesh::NO_TET;
use ldpm_engine::model::Model;
use ldpm_engine::plan::{Level, SplitContext, SplitPlan, SubdomainSplitter, MAX_LEVELS};
use ldpm_engine::sets::Selector;
use ldpm_engine::stability;
use serde::de::Error as _;
use serde::{Deserialize, Deserializer};

/// Check a plan against its model and derive its levels.
///
/// Beyond [`SplitPlan::validate`] (one level per facet, lists of the right length): every
/// particle lies on at least one level, the interface of each level is exactly its particles
/// touched by facets of another level, and the derived lists are sorted without duplicates.
pub fn validate(model: &Model, plan: &SplitPlan) -> Result<Vec<Level>, String> {
    let levels = plan.levels(model).map_err(|e| e.to_string())?;
    let np = model.n_particles();
    let nf = model.facets.len();
    let placed: usize = levels.iter().map(|l| l.facets.len()).sum();
    if placed != nf {
        return Err(format!(
            "the plan puts {placed} facets on its levels but the model has {nf}"
        ));
    }
    let mut touch = vec![0u32; np];
    for (k, &l) in plan.facet_level.iter().enumerate() {
        touch[model.facets.i[k] as usize] |= 1 << l;
        touch[model.facets.j[k] as usize] |= 1 << l;
    }
    let sorted = |v: &[u32]| v.windows(2).all(|w| w[0] < w[1]);
    let mut on_level = vec![false; np];
    for (li, level) in levels.iter().enumerate() {
        if !sorted(&level.particles) || !sorted(&level.interface) {
            return Err(format!(
                "the particle lists of level {li} are not sorted and unique"
            ));
        }
        for &p in &level.particles {
            on_level[p as usize] = true;
        }
        let expected: Vec<u32> = level
            .particles
            .iter()
            .copied()
            .filter(|&p| touch[p as usize].count_ones() > 1)
            .collect();
        if expected != level.interface {
            return Err(format!(
                "inconsistent interface of level {li}: {} of its particles are touched by another level, the plan lists {}",
                expected.len(),
                level.interface.len()
            ));
        }
    }
    if let Some(p) = on_level.iter().position(|&b| !b) {
        return Err(format!("particle {p} lies on no level"));
    }
    Ok(levels)
}

fn checked(model: &Model, plan: SplitPlan) -> Result<SplitPlan, String> {
    validate(model, &plan)?;
    Ok(plan)
}

ldpm_engine::plugin_params! {
    /// One level: the whole model.
    #[summary = "one level: every facet runs with the same step"]
    #[derive(Clone, Debug, PartialEq)]
    pub struct Single {}
}

impl SubdomainSplitter for Single {
    fn split(&self, model: &Model, _ctx: &SplitContext) -> Result<SplitPlan, String> {
        checked(model, SplitPlan::single(model))
    }
}

ldpm_engine::plugin_params! {
    /// Facets whose centroid lies in a shape go to S.
    ///
    /// For `Ids([...])` and `Set("name")` (which select particles, not points), a facet goes to S
    /// when both its particles are selected, as in material regions.
    #[summary = "facets whose centroid lies in a shape run with the short step (subdomain S)"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct Region {
        /// region of S: Box, Sphere, Cylinder, Plane, All, Ids or Set
        pub shape: Selector, unit "m";
        /// put the facets outside the shape in S
        pub invert: bool = false, unit "-";
    }
}

impl Region {
    /// The shape's own checks, prefixed with `shape: `.
    fn check(&self) -> Result<(), String> {
        self.shape.validate().map_err(|e| format!("shape: {e}"))
    }
}

impl SubdomainSplitter for Region {
    fn split(&self, model: &Model, _ctx: &SplitContext) -> Result<SplitPlan, String> {
        let np = model.n_particles();
        let member = member_mask(&self.shape, model, np).map_err(|e| format!("shape: {e}"))?;
        let f = &model.facets;
        let in_s: Vec<bool> = (0..f.len())
            .map(|k| {
                let inside = match &member {
                    Some(m) => m[f.i[k] as usize] && m[f.j[k] as usize],
                    None => self.shape.contains(f.centroid[k]),
                };
                inside != self.invert
            })
            .collect();
        checked(model, SplitPlan::two_levels(&in_s))
    }
}

/// The most levels of [`ByStableStep`]'s automatic modes, written `levels: Auto` or
/// `levels: 3` in a scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LevelCount {
    /// As many levels as pay off, at most [`MAX_LEVELS`].
    Auto,
    /// At most this many levels (1 to [`MAX_LEVELS`]).
    Count(usize),
}

impl LevelCount {
    /// The most levels allowed.
    pub fn max(self) -> usize {
        match self {
            LevelCount::Auto => MAX_LEVELS,
            LevelCount::Count(n) => n,
        }
    }
}

/// The word `Auto` (RON gives an untagged enum the identifier as a string).
struct AutoWord;

impl<'de> Deserialize<'de> for AutoWord {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        if s == "Auto" {
            Ok(AutoWord)
        } else {
            Err(D::Error::custom(format!("unknown level count {s}")))
        }
    }
}

impl<'de> Deserialize<'de> for LevelCount {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Repr {
            Count(usize),
            Word(AutoWord),
        }
        match Repr::deserialize(d) {
            Ok(Repr::Count(n)) => Ok(LevelCount::Count(n)),
            Ok(Repr::Word(AutoWord)) => Ok(LevelCount::Auto),
            Err(_) => Err(D::Error::custom(format!(
                "levels: expected Auto or a number of levels from 1 to {MAX_LEVELS}"
            ))),
        }
    }
}

ldpm_engine::plugin_params! {
    /// Levels from the particles' guaranteed local stable steps, in one of two modes.
    ///
    /// The local step b_p of a particle is [`stability::particle_steps`] of the whole model
    /// (Gershgorin row bound over its DOFs with its whole mass, prescribed DOFs excluded): the
    /// step central difference would be guaranteed stable with if every particle were like p.
    ///
    /// **Two levels** (`ByStableStep(threshold: 4.5e-7)`): facets with a particle whose b_p is
    /// below `threshold` go to S (level 0), the others to L (level 1). The suggested ratio is
    /// m = max(1, ⌊safety · Δt_L / Δt⌋), with Δt_L the smallest local step of the particles
    /// that only L facets touch and Δt the integrator's fine step.
    ///
    /// **Automatic levels** (no `threshold`: `ByStableStep()`, `ByStableStep(levels: 3)`,
    /// `ByStableStep(ratio: 2)`): level k runs with the step Δt_k = Δt · M_k, M_0 = 1 and
    /// M_{k+1} = m_k M_k with integer ratios m_k ≥ 2 (M_k computed in integers), Δt the
    /// integrator's fine step (when it gives none, safety × the smallest local step). A
    /// particle p belongs to the coarsest level whose step satisfies Δt_k ≤ safety · b_p (level
    /// 0 when none does), and a facet to the finer level of its two particles, so every
    /// particle of a level's facets has b_p ≥ Δt_k / safety. The ladder M is either
    /// - `ratio: r` given: M_k = r^k (Europlexus / LS-DYNA style with r = 2: level k holds the
    ///   particles with b_p in [r^k Δt / safety, r^(k+1) Δt / safety)), or
    /// - chosen to maximise the ideal speedup 1 / Σ_k (f_k / M_k) over central difference at
    ///   Δt (f_k the facet share of level k after the tet closure the engine applies; a
    ///   dynamic programme over integer multiples up to 65536 Δt, exact for that cost), with
    ///   level 0 never empty.
    ///
    /// At most `levels` levels (the rest go to the coarsest); levels left without facets once
    /// the engine closes the plan over tets are dropped, the ratio across them multiplied in.
    /// Interface costs are not counted. The plan's ratios are the m_k the levels were assigned
    /// with and its stable steps the smallest b_p of each level's particles off its interface
    /// (as for the two-level mode); both are suggestions that the integrator checks again
    /// against each level as it builds it (interface masses, a grading of the levels).
    #[summary = "levels from the particles' local stable steps: two levels below a threshold, or automatic levels (ratio 2 or ratios chosen for the ideal speedup); suggests the ratios"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct ByStableStep {
        /// local stable step below which a particle's facets go to S (two levels; omit it for
        /// automatic levels)
        pub threshold: Option<f64>, unit "s", optional "none (automatic levels)";
        /// safety factor: each particle runs with steps <= safety x its local stable step (two
        /// levels: on L's stable step for the suggested ratio m)
        pub safety: f64 = 0.9, unit "-";
        /// most automatic levels: Auto (up to 16) or a number from 1 to 16
        pub levels: Option<LevelCount>, unit "-", optional "Auto";
        /// integer ratio (>= 2) between successive automatic levels
        pub ratio: Option<usize>, unit "-", optional "chosen to maximise the ideal speedup";
    }
}

/// [`ByStableStep`]'s automatic levels with what they were chosen from.
#[derive(Clone, Debug, PartialEq)]
pub struct AutoLevels {
    /// The plan (before the engine's tet closure), with its suggested ratios and the stable
    /// step of each level off its interface.
    pub plan: SplitPlan,
    /// Step of each level Δt_k = Δt · M_k [s], finest first.
    pub steps: Vec<f64>,
    /// Step multiple M_k of each level (M_0 = 1) [-].
    pub multiples: Vec<u64>,
    /// Guaranteed local stable step of every model particle on the whole model [s], by model
    /// id ([`stability::particle_steps`]).
    pub local_steps: Vec<f64>,
    /// Ideal speedup 1 / Σ_k (f_k / M_k) of the plan closed over tets over central difference
    /// at the finest step [-].
    pub speedup_ideal: f64,
}

/// Smallest safety factor [-]: below it, every particle would run more than a thousand times
/// below its stable step; with 1e-320 no level can run the finest step and the plan loses
/// its levels.
pub const MIN_SAFETY: f64 = 1e-3;

/// Largest step multiple the optimising mode considers [-].
const MAX_MULTIPLE: usize = 1 << 16;

impl ByStableStep {
    /// Ranges: threshold > 0 finite and no automatic-level parameter beside it, levels from 1
    /// to [`MAX_LEVELS`], ratio ≥ 2, safety from [`MIN_SAFETY`] to 1.
    fn check(&self) -> Result<(), String> {
        if let Some(t) = self.threshold {
            if !(t > 0.0 && t.is_finite()) {
                return Err(format!("threshold must be > 0 s, got {t}"));
            }
            if self.levels.is_some() || self.ratio.is_some() {
                return Err(
                    "give either threshold (two levels) or levels/ratio (automatic levels), not both"
                        .into(),
                );
            }
        }
        if let Some(LevelCount::Count(n)) = self.levels {
            if n == 0 || n > MAX_LEVELS {
                return Err(format!("levels must be Auto or 1 to {MAX_LEVELS}, got {n}"));
            }
        }
        if let Some(r) = self.ratio {
            if r < 2 {
                return Err(format!("ratio must be an integer >= 2, got {r}"));
            }
        }
        if !(self.safety > 0.0 && self.safety <= 1.0) {
            return Err(format!("safety must be in (0, 1], got {}", self.safety));
        }
        if self.safety < MIN_SAFETY {
            return Err(format!(
                "safety must be at least {MIN_SAFETY:e}: a smaller factor asks for steps more than a thousand times below the stable step (a typo?), got {}",
                ldpm_engine::validate::num(self.safety)
            ));
        }
        Ok(())
    }

    /// Two-level mode: the plan and the two stable steps [s]: (plan, smallest local step of a
    /// particle of S, smallest local step of a particle touched by L facets only). An error
    /// without `threshold`.
    pub fn split_with_steps(&self, model: &Model) -> Result<(SplitPlan, f64, f64), String> {
        let threshold = self
            .threshold
            .ok_or("the two-level mode of ByStableStep needs a threshold")?;
        let steps = stability::particle_steps(model);
        let f = &model.facets;
        let in_s: Vec<bool> = (0..f.len())
            .map(|k| steps[f.i[k] as usize].min(steps[f.j[k] as usize]) < threshold)
            .collect();
        let mut plan = SplitPlan::two_levels(&in_s);
        let levels = validate(model, &plan)?;
        let (s, l) = (&levels[0], &levels[1]);
        let dt_s = s
            .particles
            .iter()
            .map(|&q| steps[q as usize])
            .fold(f64::INFINITY, f64::min);
        let dt_l = bulk_step(l, &steps);
        plan.stable_steps = vec![dt_s, dt_l];
        Ok((plan, dt_s, dt_l))
    }

    /// Two-level mode: the ratio m = max(1, ⌊safety · Δt_L / Δt⌋) for the fine step `dt` [s]
    /// and the stable step of L `dt_l` [s] (1 when L has no stiffness; none for a step that is
    /// not > 0).
    pub fn ratio_for(&self, dt: f64, dt_l: f64) -> Option<usize> {
        if dt.is_nan() || dt <= 0.0 {
            return None;
        }
        if !dt_l.is_finite() {
            return Some(1);
        }
        Some(((self.safety * dt_l / dt).floor() as usize).max(1))
    }

    /// Automatic levels for the finest step `dt` [s] (not > 0 or not finite: safety × the
    /// smallest local step of a particle with facets); see the type's docs.
    pub fn split_auto(&self, model: &Model, dt: f64) -> Result<AutoLevels, String> {
        let local = stability::particle_steps(model);
        let f = &model.facets;
        let nf = f.len();
        let safety = self.safety;
        // A facet's bound: the smaller local step of its two particles [s].
        let bound: Vec<f64> = (0..nf)
            .map(|k| local[f.i[k] as usize].min(local[f.j[k] as usize]))
            .collect();
        let b_min = bound.iter().copied().fold(f64::INFINITY, f64::min);
        let base = if dt.is_finite() && dt > 0.0 {
            dt
        } else {
            safety * b_min
        };
        let max_levels = self.levels.unwrap_or(LevelCount::Auto).max();
        let multiples: Vec<u64> = if nf == 0 || !(base.is_finite() && base > 0.0) {
            vec![1]
        } else {
            // What the ladder is chosen from: a facet's bound in units of Δt / safety, the
            // smallest over its tet when the engine will close the plan over tets (the closure
            // puts every facet of a tet on the level of its finest facet).
            let closed = tet_closed(model, &bound);
            let e: Vec<f64> = closed.iter().map(|&b| safety * b / base).collect();
            match self.ratio {
                Some(r) => geometric_multiples(r as u64, max_levels, &e),
                None => optimal_multiples(&e, max_levels),
            }
        };
        let steps: Vec<f64> = multiples.iter().map(|&m| base * m as f64).collect();
        let facet_level: Vec<u8> = bound
            .iter()
            .map(|&b| steps.iter().rposition(|&st| st <= safety * b).unwrap_or(0) as u8)
            .collect();
        let nl = multiples.len();
        let mut plan = SplitPlan {
            facet_level,
            n_levels: nl,
            ratios: vec![None; nl - 1],
            stable_steps: vec![f64::NAN; nl],
        };
        // Drop the levels the tet closure leaves without facets: their facets all have a
        // finer facet in their tet, so they go to the coarsest kept level below (which the
        // closure would move them to or past); the ratios across are multiplied in.
        let mut closed_plan = plan.clone();
        closed_plan.close_over_tets(model);
        let counts = closed_plan.facet_counts();
        let mut keep: Vec<usize> = (0..nl).filter(|&k| counts[k] > 0).collect();
        if keep.is_empty() {
            keep.push(nl - 1);
        }
        let map: Vec<u8> = (0..nl)
            .map(|k| keep.iter().rposition(|&q| q <= k).unwrap_or(0) as u8)
            .collect();
        for l in &mut plan.facet_level {
            *l = map[*l as usize];
        }
        let m0 = multiples[keep[0]];
        let multiples: Vec<u64> = keep.iter().map(|&k| multiples[k] / m0).collect();
        let nl = keep.len();
        plan.n_levels = nl;
        plan.ratios = multiples
            .windows(2)
            .map(|w| Some((w[1] / w[0]) as usize))
            .collect();
        plan.stable_steps = vec![f64::NAN; nl];
        let levels = validate(model, &plan)?;
        plan.stable_steps = levels.iter().map(|l| bulk_step(l, &local)).collect();
        let mut closed_plan = plan.clone();
        closed_plan.close_over_tets(model);
        let per_level: Vec<(usize, f64)> = closed_plan
            .facet_counts()
            .into_iter()
            .zip(&multiples)
            .map(|(n, &m)| (n, m as f64))
            .collect();
        Ok(AutoLevels {
            steps: multiples.iter().map(|&m| base * m as f64).collect(),
            speedup_ideal: ldpm_engine::plan::speedup_ideal(&per_level),
            plan,
            multiples,
            local_steps: local,
        })
    }
}

impl SubdomainSplitter for ByStableStep {
    fn split(&self, model: &Model, ctx: &SplitContext) -> Result<SplitPlan, String> {
        if self.threshold.is_none() {
            return self.split_auto(model, ctx.dt).map(|a| a.plan);
        }
        let (mut plan, _, dt_l) = self.split_with_steps(model)?;
        plan.ratios = vec![self.ratio_for(ctx.dt, dt_l)];
        Ok(plan)
    }
}

/// Each facet's `bound` replaced by the smallest over its tet's facets when the model reads
/// the tet volumetric strain (the engine then closes plans over tets), else `bound` itself.
fn tet_closed(model: &Model, bound: &[f64]) -> Vec<f64> {
    if !model.needs_volumetric_strain() {
        return bound.to_vec();
    }
    let tets = &model.facets.tet;
    let mut tet_min = vec![f64::INFINITY; model.tets.len()];
    for (k, &t) in tets.iter().enumerate() {
        if t != NO_TET {
            tet_min[t as usize] = tet_min[t as usize].min(bound[k]);
        }
    }
    bound
        .iter()
        .zip(tets)
        .map(|(&b, &t)| if t != NO_TET { tet_min[t as usize] } else { b })
        .collect()
}

/// The multiples 1, r, r², … (at most `max_levels`, none beyond the largest finite `e`).
fn geometric_multiples(r: u64, max_levels: usize, e: &[f64]) -> Vec<u64> {
    let e_max = e
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    let mut m = vec![1u64];
    while m.len() < max_levels {
        match m[m.len() - 1].checked_mul(r) {
            Some(next) if next as f64 <= e_max && next <= 1 << 53 => m.push(next),
            _ => break,
        }
    }
    m
}

/// The ladder 1 = M_0 < M_1 < … (at most `max_levels` multiples, each dividing the next, at
/// most [`MAX_MULTIPLE`]) that minimises the cost Σ_f 1/M_{level(f)}, a facet with bound `e`
/// (in units of the finest step) going to the coarsest level with M_k ≤ e; M_1 > min e, so
/// level 0 holds a facet.
///
/// Dynamic programme on c(m) = #{f : e_f ≥ m}: G_1(m) = c(m)/m and
/// G_j(m) = min(c(m)/m, min_{r ≥ 2} (c(m) − c(rm))/m + G_{j−1}(rm)), the cost of the facets
/// with e ≥ m on at most j levels from the multiple m; the ladder's cost is
/// min(N, min_{M_1} N − c(M_1) + G_{K−1}(M_1)). Fewer levels win ties.
fn optimal_multiples(e: &[f64], max_levels: usize) -> Vec<u64> {
    let n = e.len();
    let e_max = e
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    let e_min = e.iter().copied().fold(f64::INFINITY, f64::min);
    if max_levels < 2 || n == 0 || e_max < 2.0 {
        return vec![1];
    }
    let cap = (e_max.floor() as usize).min(MAX_MULTIPLE);
    // c[m] = facets with e ≥ m (⌊e⌋ ≥ m), m = 0 ..= cap + 1.
    let mut c = vec![0usize; cap + 2];
    for &x in e {
        let v = if x >= (cap + 1) as f64 {
            cap + 1
        } else if x >= 0.0 {
            x.floor() as usize
        } else {
            0
        };
        c[v] += 1;
    }
    for m in (0..=cap).rev() {
        c[m] += c[m + 1];
    }
    let better = |cand: f64, best: f64| cand < best * (1.0 - 1e-12);
    let mut g: Vec<f64> = (0..=cap)
        .map(|m| if m == 0 { 0.0 } else { c[m] as f64 / m as f64 })
        .collect();
    // choice[j − 1][m]: the ratio to the next level from multiple m with j levels left (0: none).
    let mut choice: Vec<Vec<u32>> = vec![vec![0; cap + 1]];
    for _ in 2..max_levels {
        let mut next = g.clone();
        let mut ch = vec![0u32; cap + 1];
        for m in 2..=cap {
            let (mut best, mut arg) = (c[m] as f64 / m as f64, 0);
            let mut r = 2;
            while r * m <= cap {
                let cand = (c[m] - c[r * m]) as f64 / m as f64 + g[r * m];
                if better(cand, best) {
                    best = cand;
                    arg = r as u32;
                }
                r += 1;
            }
            next[m] = best;
            ch[m] = arg;
        }
        g = next;
        choice.push(ch);
    }
    let lo = if e_min >= 1.0 {
        (e_min.floor() as usize).saturating_add(1).max(2)
    } else {
        2
    };
    let (mut best, mut m1) = (n as f64, 0);
    for m in lo..=cap {
        let cand = (n - c[m]) as f64 + g[m];
        if better(cand, best) {
            best = cand;
            m1 = m;
        }
    }
    let mut ladder = vec![1u64];
    if m1 == 0 {
        return ladder;
    }
    let (mut m, mut j) = (m1, choice.len());
    ladder.push(m as u64);
    while j > 0 && choice[j - 1][m] != 0 {
        m *= choice[j - 1][m] as usize;
        j -= 1;
        ladder.push(m as u64);
    }
    ladder
}

ldpm_engine::plugin_params! {
    /// Facets of the named materials go to S.
    ///
    /// Materials are named by their plugin name (`model.material_names`, e.g. "Elastic"), so two
    /// entries of the same law are told apart by `indices`: the position of the material among
    /// the scene's materials that own facets, in scene order (0-based).
    #[summary = "facets of the named materials run with the short step (subdomain S)"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct ByMaterial {
        /// material (plugin) names whose facets go to S
        pub materials: Vec<String> = [], unit "-";
        /// material indices (scene order, materials owning facets) whose facets go to S
        pub indices: Vec<usize> = [], unit "-";
    }
}

impl ByMaterial {
    /// At least one material, by name or by index.
    fn check(&self) -> Result<(), String> {
        if self.materials.is_empty() && self.indices.is_empty() {
            return Err("give at least one material in materials or indices".into());
        }
        Ok(())
    }
}

impl SubdomainSplitter for ByMaterial {
    fn split(&self, model: &Model, _ctx: &SplitContext) -> Result<SplitPlan, String> {
        let nm = model.material_names.len();
        let mut chosen = vec![false; nm];
        for name in &self.materials {
            let mut found = false;
            for (k, n) in model.material_names.iter().enumerate() {
                if n == name {
                    chosen[k] = true;
                    found = true;
                }
            }
            if !found {
                return Err(format!(
                    "unknown material '{name}', expected one of: {}",
                    ldpm_engine::error::one_of(&model.material_names)
                ));
            }
        }
        for &i in &self.indices {
            if i >= nm {
                return Err(format!(
                    "material index {i} is out of range: the model has {nm} materials owning facets ({})",
                    model.material_names.join(", ")
                ));
            }
            chosen[i] = true;
        }
        let mut in_s = vec![false; model.facets.len()];
        for r in &model.ranges {
            if chosen[r.material] {
                in_s[r.start..r.end].fill(true);
            }
        }
        checked(model, SplitPlan::two_levels(&in_s))
    }
}

ldpm_engine::plugin_params! {
    /// Levels by shape: facets in `zones[k]` (the first zone holding the facet's centroid; for
    /// `Ids`/`Set`, both its particles) run on level k, the others on level `zones.len()`. The
    /// plan's stable step of each level is the smallest guaranteed local step of the particles
    /// that only that level's facets touch.
    #[summary = "any number of levels by shape: facets in zone k run on level k (0 = finest), the rest on the coarsest"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct Zones {
        /// the zones of levels 0, 1, ...: Box, Sphere, Cylinder, Plane, All, Ids or Set
        pub zones: Vec<Selector>, unit "m";
        /// step ratio suggested between level k and k+1, one per pair of levels (empty: none)
        pub ratios: Vec<usize> = [], unit "-";
    }
}

impl Zones {
    fn check(&self) -> Result<(), String> {
        if self.zones.is_empty() {
            return Err("zones: give at least one zone (one zone makes two levels)".into());
        }
        if self.zones.len() + 1 > ldpm_engine::plan::MAX_LEVELS {
            return Err(format!(
                "zones: {} zones make {} levels, more than the {} a plan may have",
                self.zones.len(),
                self.zones.len() + 1,
                ldpm_engine::plan::MAX_LEVELS
            ));
        }
        for (k, z) in self.zones.iter().enumerate() {
            z.validate().map_err(|e| format!("zones[{k}]: {e}"))?;
        }
        if !self.ratios.is_empty() && self.ratios.len() != self.zones.len() {
            return Err(format!(
                "ratios: {} levels need {} ratios (or none), got {}",
                self.zones.len() + 1,
                self.zones.len(),
                self.ratios.len()
            ));
        }
        if let Some(k) = self.ratios.iter().position(|&r| r == 0) {
            return Err(format!("ratios[{k}] must be an integer >= 1, got 0"));
        }
        Ok(())
    }
}

impl SubdomainSplitter for Zones {
    fn split(&self, model: &Model, _ctx: &SplitContext) -> Result<SplitPlan, String> {
        let np = model.n_particles();
        let members = self
            .zones
            .iter()
            .enumerate()
            .map(|(k, z)| member_mask(z, model, np).map_err(|e| format!("zones[{k}]: {e}")))
            .collect::<Result<Vec<_>, _>>()?;
        let f = &model.facets;
        let coarsest = self.zones.len() as u8;
        let facet_level: Vec<u8> = (0..f.len())
            .map(|k| {
                (0..self.zones.len())
                    .find(|&z| match &members[z] {
                        Some(m) => m[f.i[k] as usize] && m[f.j[k] as usize],
                        None => self.zones[z].contains(f.centroid[k]),
                    })
                    .map_or(coarsest, |z| z as u8)
            })
            .collect();
        let n_levels = self.zones.len() + 1;
        let mut plan = SplitPlan {
            facet_level,
            n_levels,
            ratios: if self.ratios.is_empty() {
                vec![None; n_levels - 1]
            } else {
                self.ratios.iter().map(|&r| Some(r)).collect()
            },
            stable_steps: vec![f64::NAN; n_levels],
        };
        let levels = validate(model, &plan)?;
        let steps = stability::particle_steps(model);
        plan.stable_steps = levels.iter().map(|l| bulk_step(l, &steps)).collect();
        Ok(plan)
    }
}

/// The smallest local stable step `steps` [s] of a level's particles off its interface
/// (infinite when there are none).
fn bulk_step(level: &Level, steps: &[f64]) -> f64 {
    level
        .particles
        .iter()
        .filter(|&&q| level.interface.binary_search(&q).is_err())
        .map(|&q| steps[q as usize])
        .fold(f64::INFINITY, f64::min)
}

/// For `Ids` and `Set` selectors (which select particles, not points), the particles they
/// select; `None` for shapes.
fn member_mask(sel: &Selector, model: &Model, np: usize) -> Result<Option<Vec<bool>>, String> {
    let ids: &[u32] = match sel {
        Selector::Ids(ids) => ids,
        Selector::Set(name) => model.sets.get(name).ok_or_else(|| {
            let names: Vec<&str> = model.sets.keys().map(String::as_str).collect();
            format!(
                "unknown set '{name}', expected one of: {}",
                if names.is_empty() {
                    "(no sets defined)".into()
                } else {
                    names.join(", ")
                }
            )
        })?,
        _ => return Ok(None),
    };
    let mut m = vec![false; np];
    for &p in ids {
        *m.get_mut(p as usize).ok_or_else(|| {
            format!("particle id {p} is out of range: the mesh has {np} particles")
        })? = true;
    }
    Ok(Some(m))
}

ldpm_engine::register_splitter!("Single", Single);
ldpm_engine::register_splitter!("Zones", Zones);
ldpm_engine::register_splitter!("Region", Region);
ldpm_engine::register_splitter!("ByStableStep", ByStableStep);
ldpm_engine::register_splitter!("ByMaterial", ByMaterial);
