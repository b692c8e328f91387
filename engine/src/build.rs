//! From a mesh and a material assignment to a [`Model`]: facet frames, lengths and lever arms
//! (DESIGN §3), facets sorted by material into contiguous ranges, particle masses and
//! inertias from cell volumes and the density of the particle's material.

use crate::kinematics::{facet_frame, tet_volume};
use crate::material::MaterialKernel;
use crate::mesh::{MeshData, MeshError};
use crate::model::{FacetSet, MaterialRange, Model};
use crate::sets::Selector;
use crate::validate::num;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The smallest particle mass a model may have [kg]: 1e-30 kg, about the mass of an electron.
/// A particle of a continuum model is far heavier (a micrometre grain of aerogel is about
/// 1e-16 kg); below this, a force or a stiffness over the mass overflows (a density of 1e-320
/// gives masses of 0 and infinite accelerations). With [`crate::validate::FORCE`] it bounds
/// every acceleration by 1e50 m/s².
pub const MIN_MASS: f64 = 1e-30;

/// The smallest rotational inertia a particle with rotational DOFs may have [kg·m²]: 1e-60,
/// ten orders below an electron's mass at the radius of an atom (1e-50 kg·m²), so a moment
/// over it stays finite.
pub const MIN_INERTIA: f64 = 1e-60;

/// One material of a scene and where it applies.
#[derive(Clone)]
pub struct MaterialAssign {
    /// Plugin name (for reports).
    pub name: String,
    /// The law.
    pub kernel: Arc<dyn MaterialKernel>,
    /// Where it applies: facets whose centroid lies in the region (for `Set`, both particles
    /// in the set) and particles whose centre lies in it. Later entries override earlier ones.
    pub region: Selector,
}

/// Why a model cannot be built from a mesh and a material assignment.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The mesh fails [`MeshData::validate`].
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// The assignment is empty.
    #[error("no material is assigned")]
    NoMaterial,
    /// A `Set("name")` region names a set that is not given.
    #[error("material region Set(\"{name}\") names no set")]
    UnknownRegionSet {
        /// The set named.
        name: String,
    },
    /// An `Ids` material region names a particle the mesh does not have.
    #[error(
        "material region Ids: particle id {id} is out of range: the mesh has {particles} particles"
    )]
    RegionIdOutOfRange {
        /// Position of the material in the assignment.
        material: usize,
        /// The id given.
        id: u32,
        /// Particles of the mesh.
        particles: usize,
    },
    /// A facet lies in none of the material regions.
    #[error("facet {facet} (centroid {centroid:?}) lies in no material region")]
    FacetWithoutMaterial {
        /// Facet index in the mesh.
        facet: usize,
        /// Its centroid [m].
        centroid: [f64; 3],
    },
    /// A particle's mass (its material's density × its cell volume) is below [`MIN_MASS`] or
    /// not finite.
    #[error("particle {particle} has mass {} kg (density {} kg/m^3 × cell volume {} m^3): below {} kg, the mass of an electron; a density or a mesh size in a wrong unit?", num(*mass), num(*density), num(*volume), crate::validate::bound(MIN_MASS))]
    ParticleMass {
        /// Particle id.
        particle: usize,
        /// Its mass [kg].
        mass: f64,
        /// The density of its material [kg/m³].
        density: f64,
        /// Its cell volume [m³].
        volume: f64,
    },
    /// A particle with rotational DOFs has a rotational inertia below [`MIN_INERTIA`] (or not
    /// finite) about some axis.
    #[error("particle {particle} has rotational inertia {} kg·m^2 about {axis}: below {} kg·m^2; a density or a mesh size in a wrong unit?", num(*inertia), crate::validate::bound(MIN_INERTIA))]
    ParticleInertia {
        /// Particle id.
        particle: usize,
        /// The axis ("x", "y" or "z").
        axis: &'static str,
        /// Its inertia about that axis [kg·m²].
        inertia: f64,
    },
    /// A tet of the mesh has zero volume.
    #[error("tet {tet} has zero volume")]
    ZeroVolumeTet {
        /// Tet index.
        tet: usize,
    },
}

/// Build a model with the given material assignment and no boundary conditions.
///
/// `sets` resolves `Selector::Set` regions. Every facet must receive a material.
pub fn model(
    mesh: MeshData,
    assign: &[MaterialAssign],
    sets: &BTreeMap<String, Vec<u32>>,
) -> Result<Model, ModelError> {
    mesh.validate()?;
    if assign.is_empty() {
        return Err(ModelError::NoMaterial);
    }
    let np = mesh.particles.len();
    let nf = mesh.facets.len();
    let x = &mesh.particles.position;
    for (material, a) in assign.iter().enumerate() {
        if let Selector::Ids(ids) = &a.region {
            if let Some(&id) = ids.iter().find(|&&p| p as usize >= np) {
                return Err(ModelError::RegionIdOutOfRange {
                    material,
                    id,
                    particles: np,
                });
            }
        }
    }
    // Set membership for Set(...) regions.
    let mut member: Vec<Option<Vec<bool>>> = Vec::with_capacity(assign.len());
    for a in assign {
        member.push(match &a.region {
            Selector::Set(name) => {
                let ids = sets
                    .get(name)
                    .ok_or_else(|| ModelError::UnknownRegionSet { name: name.clone() })?;
                let mut m = vec![false; np];
                for &p in ids {
                    m[p as usize] = true;
                }
                Some(m)
            }
            _ => None,
        });
    }
    let pick = |xc: glam::DVec3, pts: &[u32]| -> Option<usize> {
        (0..assign.len()).rev().find(|&a| match &member[a] {
            Some(m) => pts.iter().all(|&p| m[p as usize]),
            None => match &assign[a].region {
                Selector::Ids(ids) => pts.iter().all(|p| ids.contains(p)),
                r => r.contains(xc),
            },
        })
    };
    let mut fmat = vec![0usize; nf];
    for k in 0..nf {
        let (i, j) = (mesh.facets.i[k], mesh.facets.j[k]);
        fmat[k] = pick(mesh.facets.centroid[k], &[i, j]).ok_or_else(|| {
            ModelError::FacetWithoutMaterial {
                facet: k,
                centroid: mesh.facets.centroid[k].to_array(),
            }
        })?;
    }
    // Particle material: the region containing its centre, else the material of its first facet.
    let mut pmat = vec![usize::MAX; np];
    for k in 0..nf {
        for p in [mesh.facets.i[k] as usize, mesh.facets.j[k] as usize] {
            if pmat[p] == usize::MAX {
                pmat[p] = fmat[k];
            }
        }
    }
    for p in 0..np {
        if let Some(a) = pick(x[p], &[p as u32]) {
            pmat[p] = a;
        }
        if pmat[p] == usize::MAX {
            pmat[p] = 0;
        }
    }
    // Sort facets by material, stable in mesh order.
    let mut order: Vec<u32> = (0..nf as u32).collect();
    order.sort_by_key(|&k| fmat[k as usize]);
    let mut facets = FacetSet::default();
    let mut ranges = Vec::new();
    let mut vertices = mesh.facet_vertices.as_ref().map(|_| Vec::with_capacity(nf));
    let mut used: Vec<usize> = Vec::new();
    for (pos, &k) in order.iter().enumerate() {
        let k = k as usize;
        let a = fmat[k];
        if !used.contains(&a) {
            used.push(a);
        }
        let (i, j) = (mesh.facets.i[k], mesh.facets.j[k]);
        let (xi, xj) = (x[i as usize], x[j as usize]);
        let e = xj - xi;
        let len = e.length();
        let n = e / len;
        let (m, _) = facet_frame(n);
        let c = mesh.facets.centroid[k];
        facets.i.push(i);
        facets.j.push(j);
        facets.n.push(n);
        facets.m.push(m);
        facets.area.push(mesh.facets.area[k]);
        facets.length.push(len);
        facets.ri.push(c - xi);
        facets.rj.push(c - xj);
        facets.centroid.push(c);
        facets.tet.push(mesh.facets.tet[k]);
        facets.model_id.push(pos as u32);
        if let (Some(v), Some(src)) = (vertices.as_mut(), mesh.facet_vertices.as_ref()) {
            v.push(src[k]);
        }
    }
    // Ranges: one per material in use, indices into the `materials` list below.
    let mut start = 0;
    let mut materials = Vec::new();
    let mut names = Vec::new();
    for (slot, &a) in used.iter().enumerate() {
        let count = fmat.iter().filter(|&&f| f == a).count();
        ranges.push(MaterialRange {
            material: slot,
            start,
            end: start + count,
            history_offset: 0,
        });
        start += count;
        materials.push(assign[a].kernel.clone());
        names.push(assign[a].name.clone());
    }
    // Particles whose material is not used by any facet still need a density.
    let mut mass = vec![0.0; np];
    let mut inertia = vec![glam::DVec3::ZERO; np];
    for p in 0..np {
        let rho = assign[pmat[p]].kernel.density();
        mass[p] = rho * mesh.particles.volume[p];
        inertia[p] = mesh.particles.inertia[p] * rho;
        if !(mass[p] >= MIN_MASS && mass[p].is_finite()) {
            return Err(ModelError::ParticleMass {
                particle: p,
                mass: mass[p],
                density: rho,
                volume: mesh.particles.volume[p],
            });
        }
        if mesh.dofs == crate::mesh::DofKind::Full {
            for (axis, j) in ["x", "y", "z"].into_iter().zip(inertia[p].to_array()) {
                if !(j >= MIN_INERTIA && j.is_finite()) {
                    return Err(ModelError::ParticleInertia {
                        particle: p,
                        axis,
                        inertia: j,
                    });
                }
            }
        }
    }
    let tet_volume = mesh
        .tets
        .iter()
        .map(|t| {
            tet_volume(
                x[t[0] as usize],
                x[t[1] as usize],
                x[t[2] as usize],
                x[t[3] as usize],
            )
        })
        .collect::<Vec<_>>();
    if let Some(k) = tet_volume.iter().position(|v| v.abs() < 1e-300) {
        return Err(ModelError::ZeroVolumeTet { tet: k });
    }
    Ok(Model {
        dofs: mesh.dofs,
        x0: mesh.particles.position,
        radius: mesh.particles.radius,
        mass,
        inertia,
        facets,
        ranges,
        materials,
        material_names: names,
        tets: mesh.tets,
        tet_volume,
        constraints: Vec::new(),
        loads: Vec::new(),
        initial_velocity: Vec::new(),
        friction: Vec::new(),
        sets: sets.clone(),
        facet_vertices: vertices,
        released_facets: None,
    })
}

/// A model with one material everywhere and no boundary conditions (tests, tools).
pub fn single_material(
    mesh: MeshData,
    name: &str,
    kernel: Arc<dyn MaterialKernel>,
) -> Result<Model, ModelError> {
    model(
        mesh,
        &[MaterialAssign {
            name: name.to_string(),
            kernel,
            region: Selector::All,
        }],
        &BTreeMap::new(),
    )
}
