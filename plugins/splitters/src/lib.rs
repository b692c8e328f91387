//! Subdomain splitters: which facets run with the short step Δt (subdomain S) and which with
//! the long step mΔt (subdomain L) of a multi-time-step integrator (DESIGN §6).
//!
//! - "Single": one subdomain; every facet in L (GC then equals central difference).
//! - "Region": facets whose centroid lies in a shape go to S
//!   (`Region(shape: Box(min: (0, 0, 0.05), max: (0.03, 0.03, 0.1)))`).
//! - "ByStableStep": facets with a particle whose guaranteed local stable step is below a
//!   threshold go to S (`ByStableStep(threshold: 2e-7)`); suggests the ratio m.
//! - "Zones": any number of levels by shape: a facet whose centroid lies in zone k (the first
//!   that holds it) runs on level k, the rest on the coarsest level
//!   (`Zones(zones: [Sphere(...), Box(...)])` gives three levels).
//! - "ByMaterial": facets of the named materials go to S (`ByMaterial(materials: ["Polymer"])`,
//!   or by position in the scene's material list, `ByMaterial(indices: [1])`).
//!
//! A splitter returns plain data, a [`SplitPlan`] (level 0 = S, level 1 = L for the two-level
//! splitters here, one level for "Single"); [`validate`] checks it (one level per facet,
//! interface = particles touched by more than one level, every particle on a level) and every
//! splitter here runs it before returning.

use ldpm_engine::model::{Domain, Model};
use ldpm_engine::plan::{Level, SplitContext, SplitPlan, SubdomainSplitter};
use ldpm_engine::sets::Selector;
use ldpm_engine::stability;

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

ldpm_engine::plugin_params! {
    /// Facets with a particle whose guaranteed local stable step is below `threshold` go to S.
    ///
    /// The local step of a particle is [`stability::local_steps`] on the whole model (Gershgorin
    /// row bound over its DOFs, prescribed DOFs excluded). The suggested ratio is
    /// m = max(1, ⌊safety · Δt_L / Δt⌋), with Δt_L the smallest local step of the particles that
    /// only L facets touch and Δt the integrator's fine step.
    #[summary = "facets with a particle whose local stable step is below a threshold run with the short step; suggests the ratio"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct ByStableStep {
        /// local stable step below which a particle's facets go to S
        pub threshold: f64, unit "s";
        /// safety factor on L's stable step for the suggested ratio m
        pub safety: f64 = 0.9, unit "-";
    }
}

impl ByStableStep {
    /// Ranges: threshold > 0 finite, safety in (0, 1].
    fn check(&self) -> Result<(), String> {
        if !(self.threshold > 0.0 && self.threshold.is_finite()) {
            return Err(format!("threshold must be > 0 s, got {}", self.threshold));
        }
        if !(self.safety > 0.0 && self.safety <= 1.0) {
            return Err(format!("safety must be in (0, 1], got {}", self.safety));
        }
        Ok(())
    }

    /// The plan and the two stable steps [s]: (plan, smallest local step of a particle of S,
    /// smallest local step of a particle touched by L facets only).
    pub fn split_with_steps(&self, model: &Model) -> Result<(SplitPlan, f64, f64), String> {
        let whole = Domain::whole(model);
        let steps = stability::local_steps(&whole);
        let f = &model.facets;
        let in_s: Vec<bool> = (0..f.len())
            .map(|k| steps[f.i[k] as usize].min(steps[f.j[k] as usize]) < self.threshold)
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

    /// The ratio m = max(1, ⌊safety · Δt_L / Δt⌋) for the fine step `dt` [s] and the stable
    /// step of L `dt_l` [s] (1 when L has no stiffness; none for a step that is not > 0).
    pub fn ratio_for(&self, dt: f64, dt_l: f64) -> Option<usize> {
        if dt.is_nan() || dt <= 0.0 {
            return None;
        }
        if !dt_l.is_finite() {
            return Some(1);
        }
        Some(((self.safety * dt_l / dt).floor() as usize).max(1))
    }
}

impl SubdomainSplitter for ByStableStep {
    fn split(&self, model: &Model, ctx: &SplitContext) -> Result<SplitPlan, String> {
        let (mut plan, _, dt_l) = self.split_with_steps(model)?;
        plan.ratios = vec![self.ratio_for(ctx.dt, dt_l)];
        Ok(plan)
    }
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
                    model.material_names.join(", ")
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
        let steps = stability::local_steps(&Domain::whole(model));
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
