//! Scenes from text, parsed and compiled with the registry a test gives. Every failure panics
//! at the calling test with the scene error as `file:line:col: message`.

use ldpm_engine::model::Model;
use ldpm_engine::registry::Registry;
use ldpm_engine::scenario::{Scene, SceneError, SceneFile};
use std::path::Path;

/// File name that scenes given as text carry in their errors.
pub const FILE: &str = "<test>";

/// Parse a scene (no mesh is built).
#[track_caller]
pub fn parse(registry: &Registry, text: &str) -> SceneFile {
    Scene::parse(text, FILE, registry).unwrap_or_else(|e| panic!("{e}"))
}

/// Parse and compile a scene; relative paths in it resolve against `dir`.
pub fn try_scene_in(registry: &Registry, text: &str, dir: &Path) -> Result<Scene, SceneError> {
    let file = Scene::parse(text, FILE, registry)?;
    Scene::compile(file, text, FILE, Path::new("test.ron"), dir)
}

/// Parse and compile a scene (relative paths resolve against the current folder).
pub fn try_scene(registry: &Registry, text: &str) -> Result<Scene, SceneError> {
    try_scene_in(registry, text, Path::new("."))
}

/// Parse and compile a scene; relative paths in it resolve against `dir`.
#[track_caller]
pub fn scene_in(registry: &Registry, text: &str, dir: &Path) -> Scene {
    try_scene_in(registry, text, dir).unwrap_or_else(|e| panic!("{e}"))
}

/// Parse and compile a scene.
#[track_caller]
pub fn scene(registry: &Registry, text: &str) -> Scene {
    scene_in(registry, text, Path::new("."))
}

/// The model of a scene.
#[track_caller]
pub fn model(registry: &Registry, text: &str) -> Model {
    scene(registry, text).model
}

/// The error of a scene that must not compile (panics if it does).
#[track_caller]
pub fn scene_error(registry: &Registry, text: &str) -> SceneError {
    match try_scene(registry, text) {
        Ok(_) => panic!("the scene compiled, but an error was expected:\n{text}"),
        Err(e) => e,
    }
}

/// Read, parse and compile a scene file.
#[track_caller]
pub fn load(registry: &Registry, path: &Path) -> Scene {
    Scene::load(path, registry).unwrap_or_else(|e| panic!("{e}"))
}
