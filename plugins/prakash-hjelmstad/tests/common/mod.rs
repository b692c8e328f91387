//! Helpers shared by the PrakashHjelmstad tests: the registry of the plugins they use, scenes
//! from text, and a direct time loop that records probes.
#![allow(dead_code)]

use ldpm_central_difference::CentralDifference;
use ldpm_engine::exec::Exec;
use ldpm_engine::integrator::{IntegratorSpec, Part, Stepper};
use ldpm_engine::model::Model;
use ldpm_engine::plan::{SplitContext, SplitPlan};
use ldpm_engine::registry::Registry;
use ldpm_engine::scenario::Scene;
use ldpm_gravouil_combescure::GravouilCombescure;
use ldpm_prakash_hjelmstad::PrakashHjelmstad;
use ldpm_test_support::RegistryBuilder;
use std::path::Path;

/// The plugins these tests use.
pub fn registry() -> Registry {
    RegistryBuilder::new()
        .material::<ldpm_elastic::Elastic>("Elastic")
        .material::<ldpm_damage_lattice::DamageLattice>("DamageLattice")
        .mesh_source::<ldpm_mesh_basic::Chain>("Chain")
        .mesh_source::<ldpm_mesh_basic::CubicLattice>("CubicLattice")
        .integrator::<CentralDifference>("CentralDifference")
        .integrator::<GravouilCombescure>("GravouilCombescure")
        .integrator::<PrakashHjelmstad>("PrakashHjelmstad")
        .splitter::<ldpm_splitters::Single>("Single")
        .splitter::<ldpm_splitters::Region>("Region")
        .splitter::<ldpm_splitters::ByStableStep>("ByStableStep")
        .splitter::<ldpm_splitters::ByMaterial>("ByMaterial")
        .build()
}

/// Parse and compile a scene given as text.
#[track_caller]
pub fn scene(text: &str) -> Scene {
    ldpm_test_support::scene::scene(&registry(), text)
}

/// Load a scene file of the repository's `scenarios/` folder.
pub fn scenario_file(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name);
    ldpm_test_support::scene::load(&registry(), &path)
}

/// The plan of the scene's splitter (one level without one) at fine step `dt`, as `ldpm run`
/// forms it: closed over tets ([`SplitPlan::close_over_tets`]).
pub fn partition(scene: &Scene, dt: f64) -> SplitPlan {
    let mut p = splitter_partition(scene, dt);
    p.close_over_tets(&scene.model);
    p
}

/// The plan exactly as the scene's splitter returns it (not closed over tets).
pub fn splitter_partition(scene: &Scene, dt: f64) -> SplitPlan {
    match &scene.file.splitter {
        Some(s) => s.value.split(&scene.model, &SplitContext { dt }).unwrap(),
        None => SplitPlan::single(&scene.model),
    }
}

/// An integrator spec these tests build steppers of, with the stepper's concrete type.
pub trait Build {
    /// The running integrator.
    type Stepper: Stepper;
    /// Build it on `model` and `plan`.
    fn make(&self, model: &Model, plan: &SplitPlan) -> Self::Stepper;
}

impl Build for GravouilCombescure {
    type Stepper = ldpm_gravouil_combescure::GravouilCombescureStepper;
    fn make(&self, model: &Model, plan: &SplitPlan) -> Self::Stepper {
        self.stepper(model, plan).unwrap()
    }
}

impl Build for PrakashHjelmstad {
    type Stepper = ldpm_prakash_hjelmstad::PrakashHjelmstadStepper;
    fn make(&self, model: &Model, plan: &SplitPlan) -> Self::Stepper {
        self.stepper(model, plan).unwrap()
    }
}

impl Build for CentralDifference {
    type Stepper = Box<dyn Stepper>;
    fn make(&self, model: &Model, plan: &SplitPlan) -> Self::Stepper {
        self.build(model, plan, &Exec::Current).unwrap()
    }
}

/// Where a model DOF lives: (part, flat DOF) of its first copy.
pub fn locate(parts: &[Part<'_>], model: &Model, particle: u32, dof: usize) -> (usize, usize) {
    for (pi, p) in parts.iter().enumerate() {
        if let Some(lp) = p.domain.local_particle(particle) {
            return (pi, lp * model.ndof() + dof);
        }
    }
    panic!("particle {particle} in no part")
}

/// Displacements of every model DOF (first copy), flat.
pub fn global_u(parts: &[Part<'_>], model: &Model) -> Vec<f64> {
    let n = model.ndof();
    let mut u = vec![f64::NAN; model.n_particles() * n];
    for p in parts.iter().rev() {
        for (lp, &gp) in p.domain.global.iter().enumerate() {
            u[gp as usize * n..(gp as usize + 1) * n]
                .copy_from_slice(&p.state.u[lp * n..(lp + 1) * n]);
        }
    }
    u
}

/// Sum of the reactions of every copy of the given model DOFs [N].
pub fn reaction(parts: &[Part<'_>], model: &Model, particles: &[u32], dof: usize) -> f64 {
    let n = model.ndof();
    let mut r = 0.0;
    for p in parts {
        for &q in particles {
            if let Some(lp) = p.domain.local_particle(q) {
                r += p.state.reaction[lp * n + dof];
            }
        }
    }
    r
}

/// Ledger totals over the parts: (shadow kinetic + W_int + W_damp − W_ext − E*(0), W_ext, W_iface).
pub fn balance(parts: &[Part<'_>]) -> (f64, f64, f64) {
    let (mut e, mut w_ext, mut w_if) = (0.0, 0.0, 0.0);
    for p in parts {
        let l = &p.state.ledger;
        e += p.state.shadow_kinetic(&p.domain.mass) + l.internal_work + l.damping_work
            - l.external_work
            - l.initial_kinetic;
        w_ext += l.external_work;
        w_if += l.interface_work;
    }
    (e, w_ext, w_if)
}

/// Build a stepper of `spec` on the model and plan and take `steps` macro steps, calling
/// `each(stepper, step, t)` after every one (and once at step 0); returns the stepper.
pub fn drive<B: Build>(
    spec: &B,
    model: &Model,
    plan: &SplitPlan,
    steps: u64,
    mut each: impl FnMut(&B::Stepper, u64, f64),
) -> B::Stepper {
    let mut integ = spec.make(model, plan);
    each(&integ, 0, 0.0);
    let h = integ.macro_step();
    for k in 0..steps {
        integ.advance(k as f64 * h);
        each(&integ, k + 1, (k + 1) as f64 * h);
    }
    integ
}

/// Largest |a − b| over the largest |b|.
pub fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let d = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    d / scale
}
