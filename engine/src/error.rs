//! The engine's error types, one per layer, in one place:
//!
//! - [`RegistryError`]: a plugin name registered twice;
//! - [`SpecError`]: a plugin spec such as `Elastic(e0: -1)` that does not parse or build
//!   (line and column within the spec);
//! - [`MeshError`]: a mesh that fails [`crate::mesh::MeshData::validate`];
//! - [`SetError`]: a selector with bad parameters, or ids beyond the mesh;
//! - [`ModelError`]: a model that cannot be built from a mesh and materials
//!   ([`crate::build::model`]);
//! - [`SceneError`]: anything wrong with a scene file, located at the offending value
//!   (`file:line:col: message`), with its [`SceneErrorKind`].
//!
//! Plugins' own range checks (`Plugin::validate`, `MeshSource::build`) return plain messages;
//! the layer that calls them adds the context.

pub use crate::build::ModelError;
pub use crate::mesh::MeshError;
pub use crate::registry::{RegistryError, SpecError};
pub use crate::scenario::{SceneError, SceneErrorKind};
pub use crate::sets::SetError;
