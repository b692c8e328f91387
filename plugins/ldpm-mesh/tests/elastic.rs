//! Elastic LDPM prism: apparent E and ν against the affine estimates.

mod common;
use ldpm_mesh_gen::{LdpmMesh, ShapeSpec};

fn prism() -> LdpmMesh {
    LdpmMesh {
        shape: ShapeSpec::Box {
            size: [0.1, 0.05, 0.05],
            origin: [0.0; 3],
        },
        d_min: 0.004,
        d_max: 0.008,
        n_f: 0.5,
        volume_fraction: 0.7,
        seed: 11,
        zones: vec![],
        surface_spacing: 1.0,
        max_trials: 100_000,
    }
}

#[test]
fn prism_apparent_e_and_nu_match_affine_estimates() {
    let (mesh, _) = prism().generate().unwrap();
    let e0 = 60e9;
    for alpha in [0.25, 0.5] {
        let t = std::time::Instant::now();
        let r = common::uniaxial(mesh.clone(), e0, alpha);
        let (e_aff, nu_aff) = common::affine(alpha);
        let de = r.e / (e_aff * e0) - 1.0;
        let dnu = r.nu / nu_aff - 1.0;
        println!(
            "alpha {alpha}: E = {:.4e} Pa (affine {:.4e}, {:+.2}%), nu = {:.4} (affine {:.4}, {:+.2}%), BiCGSTAB {} its, residual {:.1e}, {:.2} s",
            r.e, e_aff * e0, 100.0 * de, r.nu, nu_aff, 100.0 * dnu, r.iterations, r.residual, t.elapsed().as_secs_f64()
        );
        assert!(r.residual < 1e-8);
        assert!(de.abs() < 0.10, "E deviates by {:.1}%", 100.0 * de);
        assert!(dnu.abs() < 0.10, "nu deviates by {:.1}%", 100.0 * dnu);
    }
}

/// Seed and size sweep (slow): `cargo test -p ldpm-mesh-gen --test elastic -- --ignored --nocapture`.
#[test]
#[ignore]
fn seed_sweep() {
    for (seed, ss, dmin) in [
        (1u64, 1.0, 0.004),
        (2, 1.0, 0.004),
        (3, 1.0, 0.004),
        (11, 1.5, 0.004),
        (11, 1.0, 0.003),
    ] {
        let mut g = prism();
        g.seed = seed;
        g.surface_spacing = ss;
        g.d_min = dmin;
        g.d_max = 2.0 * dmin;
        let (m, _) = g.generate().unwrap();
        let n = m.particles.len();
        for alpha in [0.25, 0.5] {
            let r = common::uniaxial(m.clone(), 60e9, alpha);
            let (e, nu) = common::affine(alpha);
            let (de, dnu) = (r.e / (e * 60e9) - 1.0, r.nu / nu - 1.0);
            println!("seed {seed} surface_spacing {ss} d_min {dmin} ({n} nodes) alpha {alpha}: dE {:+.2}% dnu {:+.2}%", 100.0 * de, 100.0 * dnu);
            assert!(de.abs() < 0.1 && dnu.abs() < 0.1);
        }
    }
}
