//! The dog-bone-like tension specimen of `scenarios/dogbone-cubic.ron` (cubic lattice with
//! rotations, a light refined-like neck core with an 8x smaller stable step): GC (Δt, mΔt with
//! the splitter's suggested m) against central difference with Δt. Reaction-force histories
//! agree within 2% of the peak before the peak, the peak forces within 3%; the measured
//! speedup is reported beside the ideal 1/(f + (1 − f)/m).

mod common;
use common::*;
use ldpm_central_difference::CentralDifference;
use ldpm_engine::exec::Exec;
use ldpm_engine::integrator::Stepper;
use ldpm_engine::plan::SplitContext;
use ldpm_engine::run::{self, RunOptions, Status};
use ldpm_gravouil_combescure::GravouilCombescure;
use std::time::Instant;

#[test]
fn dogbone_reaction_history_and_peak_match_central_difference() {
    let sc = scenario_file("dogbone-cubic.ron");
    let model = &sc.model;
    let dt = sc.file.integrator.value.fine_step();
    let split = sc.file.splitter.as_ref().unwrap();
    let ctx = SplitContext { dt };
    let mut part = split.value.split(model, &ctx).unwrap();
    part.close_over_tets(model);
    let m = part.ratios[0].unwrap();
    let duration = sc.file.duration.0;
    let coarse_steps = (duration / (m as f64 * dt)).round() as u64;
    let bottom = model.sets["bottom"].clone();
    let z = 2;

    let mut f_cd = Vec::new();
    let cd = CentralDifference::new(dt, 0.0);
    let t0 = Instant::now();
    drive(&cd, model, &part, coarse_steps * m as u64, |i, k, _| {
        if k % m as u64 == 0 {
            f_cd.push(reaction(&i.parts(), model, &bottom, z));
        }
    });
    let wall_cd = t0.elapsed().as_secs_f64();

    let mut f_gc = Vec::new();
    let gc_spec = GravouilCombescure::new(dt, Some(m));
    let t0 = Instant::now();
    let gc = drive(&gc_spec, model, &part, coarse_steps, |i, _, _| {
        f_gc.push(reaction(&i.parts(), model, &bottom, z))
    });
    let wall_gc = t0.elapsed().as_secs_f64();

    // The reaction at the held face is negative in tension: compare magnitudes.
    let (k_peak, peak_cd) = f_cd
        .iter()
        .enumerate()
        .map(|(k, f)| (k, -f))
        .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
    let peak_gc = f_gc.iter().map(|f| -f).fold(f64::NEG_INFINITY, f64::max);
    let before = (0..=k_peak)
        .map(|k| (f_gc[k] - f_cd[k]).abs())
        .fold(0.0, f64::max)
        / peak_cd;
    let rms = ((0..f_cd.len())
        .map(|k| (f_gc[k] - f_cd[k]).powi(2))
        .sum::<f64>()
        / f_cd.len() as f64)
        .sqrt()
        / peak_cd;
    let peak_err = (peak_gc - peak_cd).abs() / peak_cd;
    let ns = part.facet_counts()[0];
    let f = ns as f64 / part.facet_level.len() as f64;
    let ideal = 1.0 / (f + (1.0 - f) / m as f64);
    let ie = gc.interface().unwrap();
    let parts = gc.parts();
    let w_ext: f64 = parts.iter().map(|p| p.state.ledger.external_work).sum();
    println!(
        "dog-bone: {} facets, f = {f:.4} in S, m = {m} (suggested), dt = {dt:e} s",
        part.facet_level.len()
    );
    println!(
        "  peak reaction: CD {peak_cd:.6e} N at t = {:.4e} s, GC {peak_gc:.6e} N: difference {:.4}%",
        k_peak as f64 * m as f64 * dt,
        100.0 * peak_err
    );
    println!(
        "  history before the peak: max |F_GC - F_CD| = {:.4}% of the peak; rms over the run {:.4}%",
        100.0 * before,
        100.0 * rms
    );
    println!(
        "  interface energy {:.4e} J = {:.3e} of W_ext; max velocity jump {:.2e} m/s, drift {:.2e} m",
        ie.interface_energy,
        ie.interface_energy / w_ext,
        ie.velocity_jump,
        ie.displacement_drift
    );
    println!(
        "  wall: CD {wall_cd:.3} s, GC {wall_gc:.3} s: measured speedup {:.2} (ideal {ideal:.2})",
        wall_cd / wall_gc
    );
    assert!(peak_cd > 0.0);
    assert!(before < 0.02, "history before the peak differs by {before}");
    assert!(peak_err < 0.03, "peak differs by {peak_err}");
    assert!(ie.velocity_jump < 1e-9);

    // The scene itself runs through the run loop and completes.
    let summary = run::run(
        run::prepare(sc, &Exec::Current).unwrap_or_else(|e| panic!("{e}")),
        &RunOptions {
            no_files: true,
            ..Default::default()
        },
        &Exec::Current,
    );
    assert_eq!(summary.status, Status::Completed, "{}", summary.message);
    assert!((summary.speedup_ideal - ideal).abs() < 1e-9);
    assert_eq!(summary.levels[0].facets, ns);
}
