//! The force kernel's AVX2 build against its baseline build, bit for bit (issue 16):
//! `MaterialKernel::update_chunk` runs the AVX2 build where the processor has it; both
//! builds must give the same tractions, histories and forces, so the same history rows
//! (energies through the fused ledger, monitors) and final displacements. Scenes with
//! DamageLattice cracking (rotations, central difference and GC), Polymer (volumetric
//! stresses) and an elastic bar.

use ldpm_engine::exec::Exec;
use ldpm_engine::material::{avx2_kernel, use_baseline_kernel};
use ldpm_engine::run::{self, RunOptions, Status, Summary};
use std::path::Path;

/// The whole run of `scene` with the baseline (`true`) or the AVX2 (`false`) kernel.
fn run_scene(scene: &str, baseline: bool) -> Summary {
    use_baseline_kernel(baseline);
    let reg = ldpm::registry().unwrap();
    let p = ldpm::prepare(Path::new(scene), &reg, &Exec::Current)
        .unwrap_or_else(|e| panic!("{scene}: {}", e.1));
    let s = run::run(
        p,
        &RunOptions {
            no_files: true,
            keep_history: true,
            ..Default::default()
        },
        &Exec::Current,
    );
    use_baseline_kernel(false);
    assert_eq!(s.status, Status::Completed, "{scene}: {}", s.message);
    s
}

#[test]
fn the_avx2_kernel_gives_the_bits_of_the_baseline_kernel() {
    if !avx2_kernel() {
        // The comparison needs both builds: say so rather than compare the baseline with itself.
        eprintln!("note: this processor has no AVX2: only the baseline kernel runs here");
        return;
    }
    for scene in [
        "scenarios/prism-tension.ron",
        "scenarios/polymer-prism.ron",
        "scenarios/dogbone-cubic.ron",
        "scenarios/bar-wave.ron",
    ] {
        let (a, b) = (run_scene(scene, true), run_scene(scene, false));
        let (ha, hb) = (a.history.as_ref().unwrap(), b.history.as_ref().unwrap());
        assert_eq!(ha.columns, hb.columns);
        assert_eq!(ha.rows.len(), hb.rows.len(), "{scene}: rows");
        assert!(ha.rows.len() > 10, "{scene}: a run of some steps");
        for (k, (r1, r2)) in ha.rows.iter().zip(&hb.rows).enumerate() {
            for (c, (x, y)) in r1.iter().zip(r2).enumerate() {
                assert_eq!(
                    x.to_bits(),
                    y.to_bits(),
                    "{scene}: history row {k} column {}: {x:e} (baseline) vs {y:e} (AVX2)",
                    ha.columns[c]
                );
            }
        }
        assert_eq!(a.final_displacement.len(), b.final_displacement.len());
        for (k, (x, y)) in a
            .final_displacement
            .iter()
            .zip(&b.final_displacement)
            .enumerate()
        {
            assert_eq!(
                x.to_bits(),
                y.to_bits(),
                "{scene}: final displacement {k}: {x:e} (baseline) vs {y:e} (AVX2)"
            );
        }
        // The runs must have loaded the facets (a run that stayed at rest would compare zeros).
        assert!(
            a.final_displacement.iter().any(|u| *u != 0.0),
            "{scene}: nothing moved"
        );
    }
}
