//! The stable step of a 1-D chain of equal masses m joined by springs k = e_n A / h: the
//! highest frequency of the infinite chain is ω_max = 2√(k/m), so the Gershgorin bound (its
//! rows are at most 4k/m) is exactly 2/ω_max = √(m/k). A finite free chain of n particles has
//! ω_j = 2√(k/m) sin(jπ/(2n)), j < n, which power iteration finds from below.

use ldpm_engine::build;
use ldpm_engine::exec::Exec;
use ldpm_engine::model::{Domain, Model};
use ldpm_engine::run;
use ldpm_engine::stability::{gershgorin, gershgorin_rows, power_iteration};
use ldpm_test_support::law::Spring;
use ldpm_test_support::mesh::Chain;
use ldpm_test_support::scene::scene;
use ldpm_test_support::test_registry;
use std::f64::consts::PI;
use std::sync::Arc;

const E_N: f64 = 2e11;
const RHO: f64 = 7800.0;
const H: f64 = 0.01;
const A: f64 = 1e-4;

fn chain(n: usize, e_t: f64) -> Model {
    build::single_material(
        Chain::new(n, H, A).mesh(),
        "TestSpring",
        Arc::new(Spring::new(E_N, e_t, RHO)),
    )
    .unwrap()
}

/// (k [N/m], m [kg]) of the chain.
fn k_m() -> (f64, f64) {
    (E_N * A / H, RHO * H * A)
}

#[test]
fn gershgorin_bound_of_a_chain_is_two_over_omega_max() {
    let (k, m) = k_m();
    let omega_max = 2.0 * (k / m).sqrt();
    let d = Domain::whole(&chain(50, 0.25 * E_N));
    let g = gershgorin(&d);
    assert!(
        (g.dt - 2.0 / omega_max).abs() < 1e-12 * g.dt,
        "Gershgorin {:e} s vs 2/omega_max {:e} s",
        g.dt,
        2.0 / omega_max
    );
    assert!((g.omega2 - 4.0 * k / m).abs() < 1e-12 * g.omega2);
    // Controlled by an interior particle (the ends have one spring: 2k/m).
    assert!(g.particle > 0 && g.particle < 49, "{}", g.particle);
    let rows = gershgorin_rows(&d);
    assert!(
        (rows[0] - 2.0 * k / m).abs() < 1e-12 * rows[0],
        "x row of particle 0"
    );
    // The tangential rows (y, z) carry e_t: a quarter of the normal bound.
    assert!((rows[3 * 10 + 1] - k / m).abs() < 1e-12 * k / m);
}

#[test]
fn power_iteration_approaches_the_highest_frequency_from_below() {
    let n = 8;
    let (k, m) = k_m();
    let exact = 2.0 * (k / m).sqrt() * ((n - 1) as f64 * PI / (2 * n) as f64).sin();
    let d = Domain::whole(&chain(n, 0.0));
    let p = power_iteration(&d, 400);
    assert!(
        (p.dt - 2.0 / exact).abs() < 1e-6 * p.dt,
        "power iteration {:e} s vs exact {:e} s",
        p.dt,
        2.0 / exact
    );
    assert!(p.dt > gershgorin(&d).dt, "the bound is conservative");
}

#[test]
fn a_step_above_the_bound_is_refused_and_one_below_runs() {
    let (k, m) = k_m();
    let bound = (m / k).sqrt();
    let text = |dt: f64| {
        format!(
            r#"(
    mesh: TestChain(n: 20, spacing: {H}, area: {A}),
    materials: [(law: TestSpring(e_n: {E_N:e}, density: {RHO}))],
    initial: [(set: "all", dof: X, value: 0.01)],
    sets: {{ "all": All }},
    integrator: TestLeapfrog(dt: {dt:e}),
    duration: {:e},
)"#,
            200.0 * bound
        )
    };
    let prep = run::prepare(scene(&test_registry(), &text(1.01 * bound)), &Exec::Current).unwrap();
    let why = prep
        .refusal()
        .expect("a step 1 % above the bound is refused");
    assert!(
        why.starts_with(&format!(
            "the step {:.4e} s on level 0 (subdomain whole) exceeds its guaranteed stable step {:.4e} s (Gershgorin bound",
            1.01 * bound,
            bound
        )),
        "{why}"
    );
    let s = ldpm_test_support::run::run_kept(prep);
    assert_eq!(s.status, run::Status::Unstable, "{}", s.message);
    let prep = run::prepare(scene(&test_registry(), &text(0.99 * bound)), &Exec::Current).unwrap();
    assert_eq!(prep.refusal(), None);
    assert!((prep.checks[0].stable.dt - bound).abs() < 1e-12 * bound);
}
