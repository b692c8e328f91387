//! Stability of the coupled scheme: GC is stable when each subdomain is (Gravouil &
//! Combescure 2001). The run refuses a coarse step mΔt above L's guaranteed (Gershgorin) stable
//! step, naming subdomain L; just below it, 10⁵ coarse steps run without energy growth.

mod common;
use common::*;
use ldpm_engine::exec::Exec;
use ldpm_engine::integrator::Stepper;
use ldpm_engine::run::{self, RunOptions, Status};
use ldpm_gravouil_combescure::GravouilCombescure;

/// A small fixed–free two-material chain (stiff half S, soft half L), one particle kicked.
fn text(dt: f64, m: usize, duration: f64) -> String {
    format!(
        r#"(
        mesh: Chain(n: 21, length: 0.1, area: 1e-4),
        materials: [
            (law: Elastic(e0: 200e9, density: 7800)),
            (law: Elastic(e0: 5e9, density: 19500), region: Box(min: (0.05, -1, -1), max: (1, 1, 1))),
        ],
        sets: {{ "left": Ids([0]), "kick": Ids([5]), "tip": Ids([20]) }},
        boundary: [Fixed(set: "left", dofs: [X, Y, Z])],
        initial: [(set: "kick", dof: X, value: 1.0), (set: "tip", dof: Y, value: 0.5)],
        integrator: GravouilCombescure(dt: {dt:e}, ratio: {m}),
        splitter: ByMaterial(indices: [0]),
        duration: {duration:e},
    )"#
    )
}

/// Guaranteed stable steps (S, L) of the split with ratio m.
fn bounds(m: usize) -> (f64, f64) {
    let p =
        run::prepare(scene(&text(1e-9, m, 1e-6)), &Exec::Current).unwrap_or_else(|e| panic!("{e}"));
    let get = |n: &str| p.checks.iter().find(|c| c.name == n).unwrap().stable.dt;
    (get("S"), get("L"))
}

#[test]
fn coarse_step_above_the_stable_step_of_l_is_refused_and_just_below_runs_1e5_steps() {
    let (s0, l0) = bounds(1);
    // A ratio for which both 0.99 and 1.01 of L's bound, divided by m, stay below S's bound.
    let m = (1.02 * l0 / s0).ceil() as usize;
    let (s, l) = bounds(m);
    assert_eq!(
        (s, l),
        (s0, l0),
        "the balanced mass split does not depend on m"
    );
    println!(
        "stable steps: S {s:.4e} s, L {l:.4e} s (ratio {:.3}); m = {m}",
        l / s
    );

    // Above: refused, naming subdomain L.
    let dt_above = 1.01 * l / m as f64;
    assert!(dt_above < s);
    let prep = run::prepare(scene(&text(dt_above, m, 1e-4)), &Exec::Current)
        .unwrap_or_else(|e| panic!("{e}"));
    let summary = run::run(
        prep,
        &RunOptions {
            no_files: true,
            ..Default::default()
        },
        &Exec::Current,
    );
    println!(
        "m dt = 1.01 x L's bound: {:?}: {}",
        summary.status, summary.message
    );
    assert_eq!(summary.status, Status::Unstable);
    assert!(
        summary.message.contains("subdomain L"),
        "{}",
        summary.message
    );
    assert!(
        !summary.message.contains("subdomain S"),
        "{}",
        summary.message
    );

    // Just below: 10⁵ coarse steps, energy bounded by the initial energy.
    let dt = 0.99 * l / m as f64;
    let steps = 100_000u64;
    let sc = scene(&text(dt, m, steps as f64 * m as f64 * dt));
    let part = partition(&sc, dt);
    let gc_spec = GravouilCombescure::new(dt, Some(m));
    let (mut e0, mut e_max, mut e_last, mut w_if_last) = (0.0, 0.0f64, 0.0, 0.0);
    let t0 = std::time::Instant::now();
    let gc = drive(&gc_spec, &sc.model, &part, steps, |i, k, _| {
        let parts = i.parts();
        // Real mechanical energy: kinetic + stored.
        let e: f64 = parts
            .iter()
            .map(|p| p.state.kinetic(&p.domain.mass) + p.domain.stored_energy(&p.state.u))
            .sum();
        if k == 0 {
            e0 = e;
        }
        e_max = e_max.max(e);
        if k == steps {
            e_last = e;
            w_if_last = balance(&parts).2;
        }
    });
    let (jump, drift) = gc.interface_extremes();
    println!(
        "m dt = 0.99 x L's bound: {steps} coarse steps in {:.2} s; E_mech max / E0 = {:.6}, final / E0 = {:.6}; interface energy {:.3e} E0; max velocity jump {jump:.2e} m/s, max drift {drift:.2e} m",
        t0.elapsed().as_secs_f64(),
        e_max / e0,
        e_last / e0,
        -w_if_last / e0
    );
    // The real energy differs from the conserved (shadow) one by (dt²/8) aᵀMa ≤ E0 at a stable
    // step; growth would be exponential.
    assert!(e_max < 2.0 * e0, "energy grew: {e_max} vs {e0}");
    assert!(e_last < 1.5 * e0, "energy grew: {e_last} vs {e0}");
    assert!(
        -w_if_last >= -1e-6 * e0,
        "the interface created energy: {w_if_last}"
    );
    assert!(jump < 1e-9);
    // The same scene through the run loop: its health check agrees.
    let prep = run::prepare(scene(&text(dt, m, 2e4 * m as f64 * dt)), &Exec::Current)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(prep.problems.is_empty(), "{:?}", prep.problems);
    let summary = run::run(
        prep,
        &RunOptions {
            no_files: true,
            ..Default::default()
        },
        &Exec::Current,
    );
    assert_eq!(summary.status, Status::Completed, "{}", summary.message);
}
