//! # ldpm-test-support
//!
//! Helpers shared by the tests of the ldpm crates (a dev-dependency only; never published).
//! It depends on `ldpm-engine` alone, so the engine's own integration tests can use it:
//!
//! - [`registry`]: [`RegistryBuilder`], a registry of exactly the plugins a test names, and
//!   [`test_registry`] with the built-in test plugins below.
//! - [`scene`]: parse and compile a scene from text with a given registry; failures panic with
//!   `file:line:col: message` at the calling test.
//! - [`run`]: prepare a scene and run it with no files, keeping the history.
//! - [`solve`]: one iterative solver for the tests that solve static problems
//!   (Jacobi-preconditioned BiCGSTAB on the action of the stiffness), with prescribed DOFs.
//! - Built-in test plugins, so the engine is tested with no plugin crate:
//!   [`law::Spring`] (linear springs, optionally coupled to the tet volumetric strain),
//!   [`mesh::Chain`] and [`mesh::Tets`] (a chain of particles, two tets),
//!   [`splitter::Bands`] (levels by bands of x) and [`stepper::Leapfrog`] (central difference
//!   on one level, written on the engine's `explicit` stages).

// `!(x > 0.0)` is how a range check rejects NaN as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod law;
pub mod mesh;
pub mod registry;
pub mod run;
pub mod scene;
pub mod solve;
pub mod splitter;
pub mod stepper;

pub use registry::{test_registry, RegistryBuilder};
