//! Central difference verified against analytic solutions: d'Alembert waves in a bar,
//! the modulus and wave speed of a cubic lattice, the conserved staggered energy, and the
//! stable step on both sides of the true critical step.

mod common;

use ldpm_engine::exec::Exec;
use ldpm_engine::run::{self, RunOptions, Status};
use ldpm_engine::stability;

const E0: f64 = 200e9;
const RHO: f64 = 7800.0;

fn wave_speed() -> f64 {
    (E0 / RHO).sqrt()
}

/// L1 error of the particle velocities against d'Alembert at t = 0.5 L/c, and the front
/// position error [m], for a bar of `n` particles hit by a velocity step v0 = −1 m/s.
fn dalembert(n: usize) -> (f64, f64, f64) {
    let c = wave_speed();
    let h = 1.0 / (n - 1) as f64;
    let dt = 0.5 * h / c;
    let t_end = 0.5 / c;
    let text = format!(
        r#"(
        mesh: Chain(n: {n}, length: 1.0, area: 1e-4),
        materials: [(law: Elastic(e0: {E0:e}, alpha: 0.25, density: {RHO:e}))],
        sets: {{ "left": Ids([0]) }},
        boundary: [Velocity(set: "left", dof: X, value: -1.0)],
        integrator: CentralDifference(dt: {dt:e}),
        duration: {t_end:e},
    )"#
    );
    let mut p = common::prepared(&text);
    let steps = (t_end / dt).round() as usize;
    let mut t = 0.0;
    for _ in 0..steps {
        p.stepper.advance(t);
        t += dt;
    }
    let (_, v) = common::fields(&p);
    let front = c * t;
    let mut err = 0.0;
    let mut x_half = 0.0;
    for k in 0..n {
        let x = k as f64 * h;
        let w = if k == 0 || k == n - 1 { 0.5 * h } else { h };
        let exact = if x < front { -1.0 } else { 0.0 };
        err += (v[3 * k] - exact).abs() * w;
        if v[3 * k] < -0.5 {
            x_half = x;
        }
    }
    (err, (x_half - front).abs(), h)
}

#[test]
fn bar_velocity_step_matches_dalembert_and_converges() {
    let ns = [51, 101, 201, 401];
    let res: Vec<(f64, f64, f64)> = ns.iter().map(|&n| dalembert(n)).collect();
    let mut orders = Vec::new();
    for k in 0..res.len() {
        let (e, front, h) = res[k];
        println!(
            "n = {:4}: L1 velocity error {e:.4e} m, front error {front:.3e} m (h = {h:.3e} m)",
            ns[k]
        );
        assert!(front <= 2.5 * h, "front off by {front} m with h = {h}");
        assert!(e < 0.05, "velocity error {e}");
        if k > 0 {
            assert!(e < res[k - 1].0, "the error must fall with refinement");
            orders.push((res[k - 1].0 / e).ln() / (res[k - 1].2 / h).ln());
        }
    }
    let (first, last) = (res[0], res[res.len() - 1]);
    let overall = (first.0 / last.0).ln() / (first.2 / last.2).ln();
    println!("observed orders of the L1 velocity error: {orders:.3?}, overall {overall:.3}");
    assert!(overall > 0.3, "observed order {overall}");
}

#[test]
fn free_chain_stable_step_is_h_over_c() {
    // A free-free chain with half-mass ends has the zig-zag eigenmode ω² = 4k/m exactly,
    // so Δt_crit = h/c. Gershgorin is a guaranteed (lower) bound: the row of the particle next
    // to a half-mass end sums to (3 + √2) k/m, so it gives h/c · √(4/(3 + √2)).
    let text = r#"(
        mesh: Chain(n: 21, length: 1.0, area: 1e-4),
        materials: [(law: Elastic(e0: 200e9, alpha: 0.25, density: 7800))],
        integrator: CentralDifference(dt: 1e-7),
        duration: 1e-6,
    )"#;
    let p = common::prepared(text);
    let parts = p.stepper.parts();
    let g = stability::gershgorin(parts[0].domain);
    let exact = (1.0 / 20.0) / wave_speed();
    let bound = exact * (4.0 / (3.0 + 2f64.sqrt())).sqrt();
    assert!((g.dt - bound).abs() < 1e-12 * exact, "{} vs {bound}", g.dt);
    let pw = stability::power_iteration(parts[0].domain, 2000);
    println!(
        "power iteration {:.6e} s, exact {exact:.6e} s, Gershgorin {:.6e} s",
        pw.dt, g.dt
    );
    assert!(
        pw.dt >= exact * (1.0 - 1e-9) && pw.dt < exact * 1.01,
        "{} vs {exact}",
        pw.dt
    );
}

fn free_chain(dt_factor: f64, allow: bool, dir: &str) -> (ldpm_engine::run::Summary, u64) {
    let n = 21;
    let h = 1.0 / (n - 1) as f64;
    let dt = dt_factor * h / wave_speed();
    let steps = 10_000u64;
    let text = format!(
        r#"(
        mesh: Chain(n: {n}, length: 1.0, area: 1e-4),
        materials: [(law: Elastic(e0: 200e9, alpha: 0.25, density: 7800))],
        sets: {{ "kick": Ids([7]) }},
        initial: [(set: "kick", dof: X, value: 1.0)],
        integrator: CentralDifference(dt: {dt:e}),
        duration: {:e},
        output: (dir: "{dir}", history_every: 1),
        health: (allow_unstable: {allow}),
    )"#,
        dt * steps as f64
    );
    let scene = common::scene(&text);
    let prep = run::prepare(scene, &Exec::Current).unwrap();
    let s = run::run(prep, &RunOptions::default(), &Exec::Current);
    (s, steps)
}

#[test]
fn just_below_the_critical_step_is_stable() {
    let dir = std::env::temp_dir().join("ldpm-test-stable");
    // 0.99 of the true critical step is above the Gershgorin bound: the scene must allow it.
    let (s, _) = free_chain(0.99, false, dir.to_str().unwrap());
    assert_eq!(s.status, Status::Unstable);
    let (s, steps) = free_chain(0.99, true, dir.to_str().unwrap());
    assert_eq!(s.status, Status::Completed, "{}", s.message);
    assert_eq!(s.steps, steps);
    assert!(
        s.energy_error_max < 1e-9,
        "energy error {}",
        s.energy_error_max
    );
}

#[test]
fn above_the_critical_step_is_refused_or_stopped() {
    let dir = std::env::temp_dir().join("ldpm-test-unstable");
    let _ = std::fs::remove_dir_all(&dir);
    let (s, _) = free_chain(1.01, false, dir.to_str().unwrap());
    assert_eq!(s.status, Status::Unstable);
    assert!(
        s.message.starts_with("the step 9.9730e-6 s on level 0 (subdomain whole) exceeds its guaranteed stable step 9.3995e-6 s (Gershgorin bound, controlled by particle "),
        "{}",
        s.message
    );
    let (s, steps) = free_chain(1.01, true, dir.to_str().unwrap());
    assert_eq!(s.status, Status::EnergyGrowth, "{}", s.message);
    println!("{}", s.message);
    assert!(
        s.message.starts_with("energy growth at step "),
        "{}",
        s.message
    );
    assert!(
        s.message.contains("above max_energy_ratio = 100"),
        "{}",
        s.message
    );
    assert!(s.steps < steps);
    // Everything written before the stop is kept: one history row per step, up to the stop.
    let csv = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    assert_eq!(csv.lines().count() as u64, s.steps + 2);
}

#[test]
fn staggered_energy_is_conserved_over_ten_thousand_steps() {
    let n = 51;
    let h = 1.0 / (n - 1) as f64;
    let dt = 0.9 * h / wave_speed();
    let text = format!(
        r#"(
        mesh: Chain(n: {n}, length: 1.0, area: 1e-4, rotations: true),
        materials: [(law: Elastic(e0: 200e9, alpha: 0.25, density: 7800))],
        sets: {{ "left": Box(min: (-1, -1, -1), max: (0.5, 1, 1)), "tip": Ids([50]) }},
        initial: [(set: "left", dof: X, value: 1.0), (set: "tip", dof: Y, value: 0.3)],
        integrator: CentralDifference(dt: {:e}),
        duration: 1.0,
    )"#,
        0.5 * dt
    );
    let mut p = common::prepared(&text);
    let energy = |p: &ldpm_engine::run::Prepared| {
        let parts = p.stepper.parts();
        let (d, s) = (parts[0].domain, parts[0].state);
        s.shadow_kinetic(&d.mass) + d.stored_energy(&s.u)
    };
    let e0 = energy(&p);
    assert!(e0 > 0.0);
    let mut dev = 0.0f64;
    let mut t = 0.0;
    for k in 0..10_000 {
        p.stepper.advance(t);
        t += p.stepper.macro_step();
        if k % 50 == 0 {
            dev = dev.max((energy(&p) - e0).abs() / e0);
        }
    }
    println!("max relative change of the staggered energy over 1e4 steps: {dev:.3e}");
    assert!(dev < 1e-9, "{dev}");
    // The plain kinetic + stored energy is not conserved to that level (the test can fail).
    let parts = p.stepper.parts();
    let plain = parts[0].state.kinetic(&parts[0].domain.mass)
        + parts[0].domain.stored_energy(&parts[0].state.u);
    assert!(((plain - e0) / e0).abs() > 1e-9);
}

/// A cubic-lattice column loaded slowly in z between rigid platens: apparent modulus E = E0
/// (no Poisson coupling with face neighbours only).
#[test]
fn cubic_lattice_apparent_modulus_is_e0() {
    let e0: f64 = 30e9;
    let rho = 2400.0;
    let h = 0.01;
    let nz = 9;
    let l = (nz - 1) as f64 * h;
    let c = (e0 / rho).sqrt();
    let t_end = 40.0 * 4.0 * l / c;
    let v = 1e-3;
    let text = format!(
        r#"(
        mesh: CubicLattice(n: (3, 3, {nz}), spacing: {h:e}),
        materials: [(law: Elastic(e0: {e0:e}, alpha: 0.25, density: {rho:e}))],
        sets: {{
            "bottom": Plane(point: (0, 0, 0), normal: (0, 0, 1)),
            "top": Plane(point: (0, 0, {l:e}), normal: (0, 0, 1), tol: 1e-9),
        }},
        boundary: [
            Fixed(set: "bottom", dofs: [X, Y, Z, RX, RY, RZ]),
            Fixed(set: "top", dofs: [X, Y, RX, RY, RZ]),
            Velocity(set: "top", dof: Z, value: {v:e}, ramp: {t_end:e}),
        ],
        integrator: CentralDifference(dt: 2e-7),
        duration: {t_end:e},
        monitors: [
            Reaction(name: "F_bottom", set: "bottom", dof: Z),
            Displacement(name: "u_top", set: "top", dof: Z),
        ],
        output: (history: false),
    )"#
    );
    let s = run::run(
        common::prepared(&text),
        &RunOptions {
            no_files: true,
            ..Default::default()
        },
        &Exec::Current,
    );
    assert_eq!(s.status, Status::Completed, "{}", s.message);
    let f = -s.monitors["F_bottom"].last;
    let u = s.monitors["u_top"].last;
    let area = (2.0 * h) * (2.0 * h);
    let e_app = (f / area) / (u / l);
    println!(
        "apparent E = {e_app:.6e} Pa vs E0 = {e0:e} ({:+.3}%)",
        100.0 * (e_app / e0 - 1.0)
    );
    assert!((e_app / e0 - 1.0).abs() < 0.01, "{e_app}");
}

/// Wave speed √(E0/ρ) of a cubic lattice: a step force at the free top of a column fixed at
/// the bottom gives the first displacement maximum at t = 2L/c.
#[test]
fn cubic_lattice_wave_speed() {
    let e0: f64 = 30e9;
    let rho = 2400.0;
    let h = 0.005;
    let nz = 81;
    let l = (nz - 1) as f64 * h;
    let c = (e0 / rho).sqrt();
    let dt = 2e-7;
    let text = format!(
        r#"(
        mesh: CubicLattice(n: (2, 2, {nz}), spacing: {h:e}, rotations: false),
        materials: [(law: Elastic(e0: {e0:e}, alpha: 0.25, density: {rho:e}))],
        sets: {{
            "bottom": Plane(point: (0, 0, 0), normal: (0, 0, 1)),
            "top": Plane(point: (0, 0, {l:e}), normal: (0, 0, 1), tol: 1e-9),
        }},
        boundary: [Fixed(set: "bottom", dofs: [X, Y, Z]), Force(set: "top", dof: Z, value: 1000.0)],
        integrator: CentralDifference(dt: {dt:e}),
        duration: 1.0,
    )"#
    );
    let mut p = common::prepared(&text);
    let top: Vec<usize> = {
        let d = p.stepper.parts()[0].domain;
        p.scene.model.sets["top"]
            .iter()
            .map(|&q| d.local_particle(q).unwrap() * 3 + 2)
            .collect()
    };
    let mean = |p: &ldpm_engine::run::Prepared| {
        let parts = p.stepper.parts();
        top.iter().map(|&d| parts[0].state.u[d]).sum::<f64>() / top.len() as f64
    };
    let (mut t, mut best, mut t_best) = (0.0, 0.0, 0.0);
    while t < 3.0 * l / c {
        p.stepper.advance(t);
        t += dt;
        let u = mean(&p);
        if u > best {
            best = u;
            t_best = t;
        }
    }
    let c_meas = 2.0 * l / t_best;
    println!(
        "wave speed {c_meas:.2} m/s vs sqrt(E0/rho) = {c:.2} m/s ({:+.3}%)",
        100.0 * (c_meas / c - 1.0)
    );
    assert!((c_meas / c - 1.0).abs() < 0.02);
}

/// A chain whose end is driven by a velocity ramped over `ramp` [s] (0: a step), at `dt_factor`
/// of the critical step, for `steps` steps, with a Fixed or Velocity end: the summary.
fn driven_chain(ramp: f64, dt_factor: f64, steps: u64, with_gc: bool) -> ldpm_engine::run::Summary {
    let n = 11;
    let h = 1.0 / (n - 1) as f64;
    let dt = dt_factor * h / wave_speed();
    let integrator = if with_gc {
        format!("GravouilCombescure(dt: {dt:e}, ratio: 3)")
    } else {
        format!("CentralDifference(dt: {dt:e})")
    };
    let text = format!(
        r#"(
        mesh: Chain(n: {n}, length: 1.0, area: 1e-4),
        materials: [(law: Elastic(e0: 200e9, alpha: 0.25, density: 7800))],
        sets: {{ "left": Ids([0]), "right": Ids([{last}]) }},
        boundary: [
            Velocity(set: "left", dof: X, value: 1.0, ramp: {ramp:e}),
            Fixed(set: "right", dofs: [X]),
        ],
        integrator: {integrator},
        splitter: Region(shape: Box(min: (-1, -1, -1), max: (0.45, 1, 1))),
        duration: {:e},
        output: (history: false),
    )"#,
        dt * steps as f64 * if with_gc { 3.0 } else { 1.0 },
        last = n - 1
    );
    let scene = common::scene(&text);
    let prep = run::prepare(scene, &Exec::Current).unwrap();
    run::run(
        prep,
        &RunOptions {
            no_files: true,
            ..Default::default()
        },
        &Exec::Current,
    )
}

#[test]
fn a_velocity_ramp_keeps_the_energy_balance_to_round_off() {
    // Issue 13: with the reaction work taken as the trapezoidal ½ (r_n + r_{n+1}) Δu, the end of
    // a velocity ramp (a kink of the prescribed motion) left an energy error of order dt/ramp
    // (9.75e-2 at 1 % of the stable step with a 1 µs ramp). The work of the boundary on a
    // prescribed DOF now includes the change of its own shadow kinetic energy.
    for (ramp, dt_factor) in [(1e-6, 0.01), (1e-5, 0.5), (3.3e-5, 0.9), (0.0, 0.5)] {
        let s = driven_chain(ramp, dt_factor, 2000, false);
        assert_eq!(s.status, Status::Completed, "{}", s.message);
        assert!(
            s.energy_error_max < 1e-10,
            "ramp {ramp} s at {dt_factor} of the critical step: energy error {}",
            s.energy_error_max
        );
    }
    // The same with two levels (the driven end in S, m = 3).
    let s = driven_chain(1e-5, 0.3, 1000, true);
    assert_eq!(s.status, Status::Completed, "{}", s.message);
    assert!(s.energy_error_max < 1e-10, "GC: {}", s.energy_error_max);
}
