//! Registries built for a test: exactly the plugins it names.
//!
//! ```
//! use ldpm_test_support::{law::Spring, mesh::Chain, RegistryBuilder};
//! use ldpm_engine::material::MaterialKernel;
//! let r = RegistryBuilder::new()
//!     .material::<Spring>("Spring")
//!     .mesh_source::<Chain>("Chain")
//!     .build();
//! assert_eq!(r.names::<dyn MaterialKernel>(), ["Spring"]);
//! ```

use crate::law::Spring;
use crate::mesh::{Chain, Tets};
use crate::splitter::Bands;
use crate::stepper::{Leapfrog, LEAPFROG};
use ldpm_engine::integrator::IntegratorSpec;
use ldpm_engine::material::{Material, MaterialKernel};
use ldpm_engine::mesh::MeshSource;
use ldpm_engine::plan::SubdomainSplitter;
use ldpm_engine::registry::{Kind, Plugin, Registration, Registry};
use serde::de::DeserializeOwned;

/// Name of [`Spring`] in [`test_registry`].
pub const SPRING: &str = "TestSpring";
/// Name of [`Chain`] in [`test_registry`].
pub const CHAIN: &str = "TestChain";
/// Name of [`Tets`] in [`test_registry`].
pub const TETS: &str = "TestTets";
/// Name of [`Bands`] in [`test_registry`].
pub const BANDS: &str = "TestBands";

/// The registration of material type `T` under `name` (for [`Registry::add`]).
pub fn material<T>(name: &'static str) -> Registration<dyn MaterialKernel>
where
    T: Material + Plugin + DeserializeOwned,
{
    ldpm_engine::material_registration!(name, T)
}

/// The registration of mesh source type `T` under `name`.
pub fn mesh_source<T>(name: &'static str) -> Registration<dyn MeshSource>
where
    T: MeshSource + Plugin + DeserializeOwned + 'static,
{
    ldpm_engine::mesh_source_registration!(name, T)
}

/// The registration of integrator type `T` under `name`.
pub fn integrator<T>(name: &'static str) -> Registration<dyn IntegratorSpec>
where
    T: IntegratorSpec + Plugin + DeserializeOwned + 'static,
{
    ldpm_engine::integrator_registration!(name, T)
}

/// The registration of splitter type `T` under `name`.
pub fn splitter<T>(name: &'static str) -> Registration<dyn SubdomainSplitter>
where
    T: SubdomainSplitter + Plugin + DeserializeOwned + 'static,
{
    ldpm_engine::splitter_registration!(name, T)
}

/// Builds a [`Registry`] by naming each plugin type; a name registered twice within a kind
/// panics at the caller.
#[derive(Default, Clone)]
pub struct RegistryBuilder {
    registry: Registry,
}

impl RegistryBuilder {
    /// An empty builder.
    pub fn new() -> Self {
        Self::default()
    }

    #[track_caller]
    fn add<K: ?Sized + Kind>(mut self, reg: Registration<K>) -> Self {
        if let Err(e) = self.registry.add(reg) {
            panic!("RegistryBuilder: {e}");
        }
        self
    }

    /// Add material type `T` as `name`.
    #[track_caller]
    pub fn material<T>(self, name: &'static str) -> Self
    where
        T: Material + Plugin + DeserializeOwned,
    {
        self.add(material::<T>(name))
    }

    /// Add mesh source type `T` as `name`.
    #[track_caller]
    pub fn mesh_source<T>(self, name: &'static str) -> Self
    where
        T: MeshSource + Plugin + DeserializeOwned + 'static,
    {
        self.add(mesh_source::<T>(name))
    }

    /// Add integrator type `T` as `name`.
    #[track_caller]
    pub fn integrator<T>(self, name: &'static str) -> Self
    where
        T: IntegratorSpec + Plugin + DeserializeOwned + 'static,
    {
        self.add(integrator::<T>(name))
    }

    /// Add splitter type `T` as `name`.
    #[track_caller]
    pub fn splitter<T>(self, name: &'static str) -> Self
    where
        T: SubdomainSplitter + Plugin + DeserializeOwned + 'static,
    {
        self.add(splitter::<T>(name))
    }

    /// Add the built-in test plugins: material `TestSpring` ([`Spring`]), mesh sources
    /// `TestChain` ([`Chain`]) and `TestTets` ([`Tets`]), splitter `TestBands` ([`Bands`]) and
    /// integrator `TestLeapfrog` ([`Leapfrog`]).
    #[track_caller]
    pub fn test_plugins(self) -> Self {
        self.material::<Spring>(SPRING)
            .mesh_source::<Chain>(CHAIN)
            .mesh_source::<Tets>(TETS)
            .splitter::<Bands>(BANDS)
            .integrator::<Leapfrog>(LEAPFROG)
    }

    /// The registry.
    pub fn build(self) -> Registry {
        self.registry
    }
}

/// A registry of the built-in test plugins only ([`RegistryBuilder::test_plugins`]).
pub fn test_registry() -> Registry {
    RegistryBuilder::new().test_plugins().build()
}
