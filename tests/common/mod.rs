//! Helpers shared by the integration tests.
#![allow(dead_code)]

use ldpm_engine::exec::Exec;
use ldpm_engine::run::{self, Prepared};
use ldpm_engine::scenario::Scene;
use std::path::Path;

/// Parse and compile a scene given as text (relative paths resolve against `tests/`).
pub fn scene(text: &str) -> Scene {
    let reg = ldpm::registry().unwrap();
    let file = Scene::parse(text, "<test>", &reg).unwrap_or_else(|e| panic!("{e}"));
    Scene::compile(
        file,
        text,
        "<test>",
        Path::new("test.ron"),
        Path::new("tests"),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// Parse, compile and prepare a scene given as text.
pub fn prepared(text: &str) -> Prepared {
    run::prepare(scene(text), &Exec::Current).unwrap_or_else(|e| panic!("{e}"))
}

/// Copy of the DOF vector of the single part of a prepared scene: (u, v).
pub fn fields(p: &Prepared) -> (Vec<f64>, Vec<f64>) {
    let parts = p.stepper.parts();
    (parts[0].state.u.clone(), parts[0].state.v.clone())
}
