//! The compiled model and its computational subdomains.
//!
//! A [`Model`] is a scene made concrete: the mesh with derived facet geometry (normal, frame,
//! length, lever arms), facets sorted by material into contiguous ranges, particle masses,
//! and boundary conditions on particle DOFs. A [`Domain`] is what an integrator advances: a set
//! of facets with the particles they touch (renumbered locally), the lumped mass of each DOF,
//! the material history of its facets only, and the prescribed DOFs and loads it owns. Central
//! difference uses one domain holding everything; Gravouil–Combescure uses two.
//!
//! Files, one idea each: [`facets`] (facet geometry), [`boundary`] (boundary time functions),
//! [`assembly`] (the chunked force-assembly layout), [`domain`] (subdomains and their force
//! evaluation); the [`Model`] itself is here. Every item is re-exported at `model::`.

pub mod assembly;
pub mod boundary;
pub mod domain;
pub mod facets;

pub use assembly::{Assembly, RangeChunks, PARALLEL_MIN_FACETS};
pub use boundary::{
    Constraint, FrictionContact, FrictionDof, Load, LoadedDof, Motion, PrescribedDof, Ramp,
};
pub use domain::{Domain, ForceStats};
pub use facets::{FacetSet, FacetSlice, MaterialRange};

use crate::material::MaterialKernel;
use crate::mesh::DofKind;
use glam::DVec3;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The compiled scene.
pub struct Model {
    /// DOF kind of the mesh.
    pub dofs: DofKind,
    /// Reference positions [m].
    pub x0: Vec<DVec3>,
    /// Particle radii [m].
    pub radius: Vec<f64>,
    /// Particle masses [kg].
    pub mass: Vec<f64>,
    /// Diagonal rotational inertia [kg·m²].
    pub inertia: Vec<DVec3>,
    /// Facets, sorted by material.
    pub facets: FacetSet,
    /// Material ranges over `facets`.
    pub ranges: Vec<MaterialRange>,
    /// Materials (one per scene entry that is used).
    pub materials: Vec<Arc<dyn MaterialKernel>>,
    /// Material names (their plugin names) for reports.
    pub material_names: Vec<String>,
    /// Tets (model particle ids).
    pub tets: Vec<[u32; 4]>,
    /// Reference tet volumes (signed) [m³].
    pub tet_volume: Vec<f64>,
    /// Prescribed DOFs.
    pub constraints: Vec<Constraint>,
    /// Applied loads.
    pub loads: Vec<Load>,
    /// Coulomb friction of sliding platens on their particles' tangential DOFs (each such
    /// DOF also carries a zero [`Load`], so the per-DOF passes read its force).
    pub friction: Vec<FrictionContact>,
    /// Initial velocities: (model particle, DOF 0..6, value [m/s or rad/s]).
    pub initial_velocity: Vec<(u32, u8, f64)>,
    /// Named particle sets.
    pub sets: BTreeMap<String, Vec<u32>>,
    /// Facet polygon vertices, for output, in model facet order.
    pub facet_vertices: Option<Vec<[DVec3; 3]>>,
    /// The number of facets once [`Model::release_facets`] dropped them, `None` while
    /// `facets` holds them.
    pub released_facets: Option<usize>,
}

impl Model {
    /// Facets of the model (also after [`Model::release_facets`]).
    pub fn n_facets(&self) -> usize {
        self.released_facets.unwrap_or(self.facets.len())
    }

    /// Drop the facets' geometry and polygon vertices (their count stays: [`Model::n_facets`]),
    /// once the domains, which hold their own copies, are built and the outputs opened: a
    /// distributed run's rank then holds facets only for its own chunks
    /// ([`crate::model::Domain::keep_own_chunks`]). Nothing may read `facets` afterwards.
    pub fn release_facets(&mut self) {
        self.released_facets = Some(self.n_facets());
        self.facets = FacetSet::default();
        self.facet_vertices = None;
    }

    /// DOFs per particle (3 or 6).
    pub fn ndof(&self) -> usize {
        self.dofs.per_particle()
    }
    /// Number of particles.
    pub fn n_particles(&self) -> usize {
        self.x0.len()
    }
    /// Whether any material reads the tet volumetric strain.
    pub fn needs_volumetric_strain(&self) -> bool {
        !self.tets.is_empty()
            && self
                .ranges
                .iter()
                .any(|r| self.materials[r.material].uses_volumetric_strain())
    }
    /// One warning per material range whose law reduces the strength of long facets
    /// ([`crate::material::Material::long_facets`]) and has facets that long: how many, the
    /// threshold, and the lowest strength they get.
    pub fn long_facet_warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        for r in &self.ranges {
            let Some(lf) = self.materials[r.material].long_facets() else {
                continue;
            };
            let lengths = &self.facets.length[r.start..r.end];
            let long: Vec<f64> = lengths
                .iter()
                .copied()
                .filter(|&l| l >= lf.threshold)
                .collect();
            if long.is_empty() {
                continue;
            }
            let longest = long.iter().copied().fold(0.0, f64::max);
            out.push(format!(
                "warning: material {}: {} of {} facets are at least {} = {:.3e} m long; their tensile strength is reduced from {:.4} MPa to sigma_t sqrt({}/l) (down to {:.4} MPa at l = {:.3e} m) so that their softening does not snap back and each still dissipates the fracture energy",
                self.material_names[r.material],
                long.len(),
                lengths.len(),
                lf.name,
                lf.threshold,
                lf.strength * 1e-6,
                lf.name,
                lf.strength_at(longest) * 1e-6,
                longest
            ));
        }
        out
    }
    /// Lumped mass of model DOF `d` of particle `p` [kg or kg·m²].
    pub(crate) fn dof_mass(&self, p: usize, d: usize) -> f64 {
        if d < 3 {
            self.mass[p]
        } else {
            self.inertia[p][d - 3]
        }
    }
}
