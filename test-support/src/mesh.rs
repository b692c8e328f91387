//! The built-in test meshes: a chain of particles and two tets.

use glam::DVec3;
use ldpm_engine::mesh::{DofKind, MeshContext, MeshData, MeshSource, NO_TET};

ldpm_engine::plugin_params! {
    /// `n` particles on the x axis, `spacing` apart from the origin, a facet of area `area`
    /// between neighbours (centroid at mid-edge). Every particle owns a cell of length
    /// `spacing` (the end particles too), so all masses are equal: ρ · spacing · area.
    #[summary = "test mesh: n particles on the x axis, equal cells, facets between neighbours"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct Chain {
        /// number of particles (>= 2)
        pub n: usize, unit "-";
        /// distance between neighbours
        pub spacing: f64 = 1.0, unit "m";
        /// facet area (and cell cross-section)
        pub area: f64 = 1.0, unit "m^2";
        /// carry rotational DOFs
        pub rotations: bool = false, unit "-";
    }
}

impl Chain {
    /// A chain of `n` particles `spacing` (m) apart with facets of area `area` (m²) and
    /// translational DOFs only.
    pub fn new(n: usize, spacing: f64, area: f64) -> Self {
        Chain {
            n,
            spacing,
            area,
            rotations: false,
        }
    }

    /// n ≥ 2, spacing and area > 0.
    fn check(&self) -> Result<(), String> {
        if self.n < 2 {
            return Err(format!("n must be >= 2 particles, got {}", self.n));
        }
        if !(self.spacing > 0.0) {
            return Err(format!("spacing must be > 0 m, got {}", self.spacing));
        }
        if !(self.area > 0.0) {
            return Err(format!("area must be > 0 m^2, got {}", self.area));
        }
        Ok(())
    }

    /// The mesh (the same as [`MeshSource::build`], without a context).
    pub fn mesh(&self) -> MeshData {
        let mut m = MeshData::new(DofKind::with_rotations(self.rotations));
        let (h, a) = (self.spacing, self.area);
        // Second moments ∫(y² + z²), ∫(x² + z²), ∫(x² + y²) of a cell of length h and square
        // section a about its node, per unit density (only read with rotations).
        let (xx, yy) = (h * h * h * a / 12.0, h * a * a / 12.0);
        let inertia = DVec3::new(2.0 * yy, xx + yy, xx + yy);
        for p in 0..self.n {
            m.particles
                .position
                .push(DVec3::new(p as f64 * h, 0.0, 0.0));
            m.particles.radius.push(0.0);
            m.particles.volume.push(h * a);
            m.particles.inertia.push(inertia);
        }
        for p in 0..self.n as u32 - 1 {
            let c = DVec3::new((p as f64 + 0.5) * h, 0.0, 0.0);
            m.facets.push(p, p + 1, c, a, NO_TET);
        }
        m
    }
}

impl MeshSource for Chain {
    fn build(&self, _ctx: &MeshContext) -> Result<MeshData, String> {
        Ok(self.mesh())
    }
}

/// The particles of [`Tets`]: the unit corner tet (0, 1, 2, 3) and the tet (1, 2, 3, 4) on
/// its slanted face (m).
pub const TET_POINTS: [[f64; 3]; 5] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 1.0, 1.0],
];

/// The tets of [`Tets`] (particle ids).
pub const TETS: [[u32; 4]; 2] = [[0, 1, 2, 3], [1, 2, 3, 4]];

ldpm_engine::plugin_params! {
    /// Two tets sharing a face ([`TET_POINTS`], [`TETS`]), one facet per edge of each tet
    /// (twelve facets: facets 0..6 belong to tet 0, 6..12 to tet 1, edges in the order
    /// 01, 02, 03, 12, 13, 23 of the tet's nodes), centroid at mid-edge.
    #[summary = "test mesh: two tets sharing a face, one facet per tet edge"]
    #[validate = Self::check]
    #[derive(Clone, Debug, PartialEq)]
    pub struct Tets {
        /// facet area
        pub area: f64 = 0.1, unit "m^2";
        /// carry rotational DOFs
        pub rotations: bool = false, unit "-";
    }
}

impl Tets {
    /// area > 0.
    fn check(&self) -> Result<(), String> {
        if !(self.area > 0.0) {
            return Err(format!("area must be > 0 m^2, got {}", self.area));
        }
        Ok(())
    }

    /// The mesh (the same as [`MeshSource::build`], without a context).
    pub fn mesh(&self) -> MeshData {
        let mut m = MeshData::new(DofKind::with_rotations(self.rotations));
        for p in TET_POINTS {
            m.particles.position.push(DVec3::from(p));
            m.particles.radius.push(0.0);
            m.particles.volume.push(0.1);
            m.particles.inertia.push(DVec3::splat(1e-3));
        }
        for (t, tet) in TETS.iter().enumerate() {
            for (a, b) in [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)] {
                let (i, j) = (tet[a], tet[b]);
                let c = 0.5
                    * (DVec3::from(TET_POINTS[i as usize]) + DVec3::from(TET_POINTS[j as usize]));
                m.facets.push(i, j, c, self.area, t as u32);
            }
        }
        m.tets = TETS.to_vec();
        m
    }
}

impl MeshSource for Tets {
    fn build(&self, _ctx: &MeshContext) -> Result<MeshData, String> {
        Ok(self.mesh())
    }
}
