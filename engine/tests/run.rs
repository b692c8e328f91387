//! A whole run of the built-in test plugins through `run::prepare` and `run::run`: the
//! integrator's own history column and report, monitors, the energy ledger, and the same
//! history bits on 1, 2 and 3 threads.

use ldpm_engine::exec::Exec;
use ldpm_engine::model::PARALLEL_MIN_FACETS;
use ldpm_engine::run::{self, Status};
use ldpm_test_support::run::{column, run_kept, run_kept_on};
use ldpm_test_support::scene::scene;
use ldpm_test_support::test_registry;

/// A steel-like bar of `n` particles 1 cm apart, its left end pushed at −1 m/s.
fn bar(n: usize, dt: f64, duration: f64) -> String {
    format!(
        r#"(
    mesh: TestChain(n: {n}, spacing: 0.01, area: 1e-4),
    materials: [(law: TestSpring(e_n: 2e11, e_t: 5e10, density: 7800))],
    sets: {{ "left": Ids([0]), "middle": Ids([{mid}]) }},
    boundary: [Velocity(set: "left", dof: X, value: -1.0), Fixed(set: "left", dofs: [Y, Z])],
    integrator: TestLeapfrog(dt: {dt:e}),
    duration: {duration:e},
    output: (history_every: 1),
    monitors: [
        Reaction(name: "F_left", set: "left", dof: X),
        Velocity(name: "v_middle", set: "middle", dof: X),
    ],
)"#,
        mid = n / 2
    )
}

#[test]
fn a_run_records_the_integrator_columns_monitors_and_a_closed_energy_ledger() {
    // c = √(E/ρ) = 5064 m/s; h/c = 1.97 µs is the stable step. 100 particles, 150 steps of
    // 1 µs: the front (1 cm per ~2 µs) has passed the middle (0.5 m ≈ 99 µs).
    let prep = run::prepare(
        scene(&test_registry(), &bar(100, 1e-6, 1.5e-4)),
        &Exec::Current,
    )
    .unwrap();
    assert_eq!(prep.n_steps(), 150);
    let s = run_kept(prep);
    assert_eq!(s.status, Status::Completed, "{}", s.message);
    assert_eq!(s.steps, 150);
    assert_eq!(s.integrator, "TestLeapfrog");
    assert_eq!(s.diagnostics["leapfrog_steps"], 150.0);
    let h = s.history.as_ref().expect("history kept");
    assert_eq!(h.rows.len(), 151);
    assert_eq!(
        column(h, "leapfrog_steps"),
        (0..=150).map(f64::from).collect::<Vec<_>>()
    );
    // The reaction is ρ c A v = 7800 · 5064 · 1e-4 ≈ 3950 N (pulling on the bar: F < 0).
    let f = column(h, "F_left");
    let tail = f[100..].iter().sum::<f64>() / 51.0;
    let rho_c_a = 7800.0 * (2e11f64 / 7800.0).sqrt() * 1e-4;
    assert!(
        (tail + rho_c_a).abs() < 0.05 * rho_c_a,
        "F_left {tail} N vs {rho_c_a} N"
    );
    // The middle has started to move with the wave (−1 m/s) by the end.
    let v = column(h, "v_middle");
    assert!(
        v[0] == 0.0 && v[150] < -0.5,
        "v_middle at the end {}",
        v[150]
    );
    // Energy ledger: with the shadow kinetic energy ½vᵀMv − (Δt²/8)aᵀMa, which central
    // difference conserves on a linear system, the balance closes to round-off; with the plain
    // kinetic energy to within the O(Δt²) difference.
    assert!(
        s.energy_error_max < 1e-9,
        "energy error {:e}",
        s.energy_error_max
    );
    let e = s.energies;
    assert!(e.external_work > 0.0);
    let balance = e.kinetic + e.stored - e.external_work;
    assert!(balance.abs() < 0.02 * e.external_work, "{e:?}");
    assert!(e.dissipated.abs() < 1e-9 * e.external_work, "{e:?}");
}

#[test]
fn the_history_is_the_same_bits_on_1_2_and_3_threads() {
    let n = PARALLEL_MIN_FACETS + 1001;
    let text = bar(n, 1e-6, 3e-5);
    let on = |threads: usize| {
        let exec = Exec::with_threads(threads).unwrap();
        let prep = run::prepare(scene(&test_registry(), &text), &exec).unwrap();
        assert!(prep.stepper.parts()[0].domain.facets.len() >= PARALLEL_MIN_FACETS);
        let s = run_kept_on(prep, &exec);
        assert_eq!(s.status, Status::Completed, "{}", s.message);
        (s.history.unwrap(), s.final_displacement)
    };
    let (h1, u1) = on(1);
    assert_eq!(h1.rows.len(), 31);
    for threads in [2, 3] {
        let (h, u) = on(threads);
        assert_eq!(h.columns, h1.columns);
        for (r, (a, b)) in h.rows.iter().zip(&h1.rows).enumerate() {
            let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(same, "history row {r} on {threads} threads: {a:?} vs {b:?}");
        }
        assert!(
            u.iter().zip(&u1).all(|(x, y)| x.to_bits() == y.to_bits()),
            "final displacement on {threads} threads"
        );
    }
}
