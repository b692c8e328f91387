//! Material "Elastic": linear elastic facets.
//!
//! σ_N = E_N ε_N, σ_M = E_T ε_M, σ_L = E_T ε_L with E_N = E0 and E_T = α E0 (DESIGN §4).
//! For a random isotropic LDPM lattice the affine estimate of the macroscopic constants is
//! E = E0 (2 + 3α)/(4 + α), ν = (1 − α)/(4 + α). No history is stored.

use ldpm_engine::material::{ElasticModuli, FacetPoint, Material};

ldpm_engine::plugin_params! {
    /// Linear elastic facet law.
    #[summary = "linear elastic facets: sigma_N = E0 eps_N, sigma_T = alpha E0 eps_T"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct Elastic {
        /// normal modulus E0
        pub e0: f64, unit "Pa";
        /// tangential/normal stiffness ratio alpha (E_T = alpha E0)
        pub alpha: f64 = 0.25, unit "-";
        /// mass density of the particles
        pub density: f64 = 2400.0, unit "kg/m^3";
    }
}

impl Elastic {
    /// Physical ranges: E0 > 0, α ≥ 0, ρ > 0, all finite.
    fn check(&self) -> Result<(), String> {
        if !(self.e0 > 0.0 && self.e0.is_finite()) {
            return Err(format!(
                "e0 must be a positive modulus in Pa, got {}",
                self.e0
            ));
        }
        if !(self.alpha >= 0.0 && self.alpha.is_finite()) {
            return Err(format!("alpha must be >= 0, got {}", self.alpha));
        }
        if !(self.density > 0.0 && self.density.is_finite()) {
            return Err(format!("density must be > 0 kg/m^3, got {}", self.density));
        }
        Ok(())
    }
}

impl Material for Elastic {
    fn elastic_moduli(&self) -> ElasticModuli {
        ElasticModuli {
            normal: self.e0,
            tangential: self.alpha * self.e0,
        }
    }
    fn density(&self) -> f64 {
        self.density
    }
    #[inline(always)]
    fn stress(&self, p: &FacetPoint, _history: &mut [f64]) -> [f64; 3] {
        let et = self.alpha * self.e0;
        [self.e0 * p.strain[0], et * p.strain[1], et * p.strain[2]]
    }
}

ldpm_engine::register_material!("Elastic", Elastic);
