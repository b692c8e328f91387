//! The built-in test law: linear springs on the facet strains.

use ldpm_engine::material::{ElasticModuli, FacetPoint, Material};

ldpm_engine::plugin_params! {
    /// Linear springs: σ_N = e_n ε_N + coupling ε_V, σ_M = e_t ε_M, σ_L = e_t ε_L. With
    /// `coupling` = 0 the law is elastic with the stored energy ½σ·ε; with `coupling` ≠ 0 it
    /// reads the tet volumetric strain ε_V (so a split plan is closed over tets).
    #[summary = "test law: linear springs sigma_N = e_n eps_N (+ coupling eps_V), sigma_T = e_t eps_T"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct Spring {
        /// normal modulus e_n
        pub e_n: f64, unit "Pa";
        /// tangential modulus e_t
        pub e_t: f64 = 0.0, unit "Pa";
        /// mass density of the particles
        pub density: f64 = 1000.0, unit "kg/m^3";
        /// modulus coupling the normal traction to the tet volumetric strain
        pub coupling: f64 = 0.0, unit "Pa";
    }
}

impl Spring {
    /// A spring law with normal modulus `e_n` and tangential modulus `e_t` (Pa), density
    /// `density` (kg/m³), no volumetric coupling.
    pub fn new(e_n: f64, e_t: f64, density: f64) -> Self {
        Spring {
            e_n,
            e_t,
            density,
            coupling: 0.0,
        }
    }

    /// e_n > 0, e_t ≥ 0, density > 0, coupling finite.
    fn check(&self) -> Result<(), String> {
        if !(self.e_n > 0.0 && self.e_n.is_finite()) {
            return Err(format!("e_n must be > 0 Pa, got {}", self.e_n));
        }
        if !(self.e_t >= 0.0 && self.e_t.is_finite()) {
            return Err(format!("e_t must be >= 0 Pa, got {}", self.e_t));
        }
        if !(self.density > 0.0 && self.density.is_finite()) {
            return Err(format!("density must be > 0 kg/m^3, got {}", self.density));
        }
        if !self.coupling.is_finite() {
            return Err(format!("coupling must be finite, got {}", self.coupling));
        }
        Ok(())
    }
}

impl Material for Spring {
    fn elastic_moduli(&self) -> ElasticModuli {
        ElasticModuli {
            normal: self.e_n,
            tangential: self.e_t,
        }
    }
    fn density(&self) -> f64 {
        self.density
    }
    fn uses_volumetric_strain(&self) -> bool {
        self.coupling != 0.0
    }
    fn stress(&self, p: &FacetPoint, _history: &mut [f64]) -> [f64; 3] {
        [
            self.e_n * p.strain[0] + self.coupling * p.volumetric_strain,
            self.e_t * p.strain[1],
            self.e_t * p.strain[2],
        ]
    }
}
