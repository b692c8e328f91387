//! The built-in test splitter: time levels by bands of x.

use ldpm_engine::model::Model;
use ldpm_engine::plan::{SplitContext, SplitPlan, SubdomainSplitter};

ldpm_engine::plugin_params! {
    /// Levels by bands of the facet centroid's x: a facet with x < `bounds[0]` is on level 0,
    /// with `bounds[k − 1]` ≤ x < `bounds[k]` on level k, beyond the last bound on level
    /// `bounds.len()`; `bounds.len() + 1` levels in all. Every suggested ratio is `ratio`;
    /// stable steps are not estimated (NaN).
    #[summary = "test splitter: levels by bands of x (bounds ascending), one ratio between levels"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct Bands {
        /// x of the band boundaries, ascending
        pub bounds: Vec<f64>, unit "m";
        /// suggested step ratio between successive levels
        pub ratio: usize = 2, unit "-";
    }
}

impl Bands {
    /// Bounds ascending and finite, ratio ≥ 1.
    fn check(&self) -> Result<(), String> {
        if self.bounds.iter().any(|b| !b.is_finite()) {
            return Err(format!("bounds must be finite, got {:?}", self.bounds));
        }
        if self.bounds.windows(2).any(|w| !(w[0] < w[1])) {
            return Err(format!(
                "bounds must be strictly ascending, got {:?}",
                self.bounds
            ));
        }
        if self.ratio == 0 {
            return Err("ratio must be >= 1, got 0".into());
        }
        Ok(())
    }

    /// The plan of `model` (what [`SubdomainSplitter::split`] returns).
    pub fn plan(&self, model: &Model) -> SplitPlan {
        let n_levels = self.bounds.len() + 1;
        SplitPlan {
            facet_level: model
                .facets
                .centroid
                .iter()
                .map(|c| self.bounds.iter().take_while(|&&b| b <= c.x).count() as u8)
                .collect(),
            n_levels,
            ratios: vec![Some(self.ratio); n_levels - 1],
            stable_steps: vec![f64::NAN; n_levels],
        }
    }
}

impl SubdomainSplitter for Bands {
    fn split(&self, model: &Model, _ctx: &SplitContext) -> Result<SplitPlan, String> {
        Ok(self.plan(model))
    }
}
