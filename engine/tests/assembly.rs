//! Force assembly of the engine on its own (the built-in test law `Spring`): one facet against
//! the hand-computed force, internal forces against the gradient of the stored energy, and the
//! same bits for any number of threads.

use glam::DVec3;
use ldpm_engine::build;
use ldpm_engine::exec::Exec;
use ldpm_engine::mesh::{DofKind, MeshData, NO_TET};
use ldpm_engine::model::{Domain, Model, PARALLEL_MIN_FACETS};
use ldpm_test_support::law::Spring;
use ldpm_test_support::mesh::{Chain, Tets};
use std::sync::Arc;

const E_N: f64 = 2.0e9;
const E_T: f64 = 0.5e9;

fn model(mesh: MeshData, law: Spring) -> Model {
    build::single_material(mesh, "TestSpring", Arc::new(law)).expect("model")
}

/// Reproducible small numbers in [−scale, scale] (a linear congruential sequence).
fn wiggle(n: usize, seed: u64, scale: f64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            scale * (2.0 * (s >> 11) as f64 / (1u64 << 53) as f64 - 1.0)
        })
        .collect()
}

/// Two particles with rotations, an oblique edge (0,0,0)→(1,2,2) of length 3 m and an
/// off-axis centroid, so the lever arms and every DOF matter.
fn pair() -> MeshData {
    let mut m = MeshData::new(DofKind::Full);
    for x in [DVec3::ZERO, DVec3::new(1.0, 2.0, 2.0)] {
        m.particles.position.push(x);
        m.particles.radius.push(0.0);
        m.particles.volume.push(1e-3);
        m.particles.inertia.push(DVec3::splat(1e-6));
    }
    m.facets.push(0, 1, DVec3::new(0.5, 1.2, 0.9), 0.02, NO_TET);
    m
}

#[test]
fn a_two_particle_facet_force_is_the_hand_computed_value() {
    let mdl = model(pair(), Spring::new(E_N, E_T, 2500.0));
    let mut dom = Domain::whole(&mdl);
    assert_eq!(dom.n_dofs(), 12);
    let u = [
        1e-4, -2e-4, 3e-4, 1e-4, 2e-4, -1e-4, // particle i: u, θ
        -3e-4, 1e-4, 2e-4, -2e-4, 1e-4, 3e-4, // particle j: u, θ
    ];
    let mut f = vec![0.0; 12];
    dom.internal_forces(&u, 0.0, &mut f);

    // By hand, in global axes: r = x_c − x, ⟦u⟧ = u_j + θ_j × r_j − u_i − θ_i × r_i, the
    // traction (e_n (n·⟦u⟧) n + e_t (⟦u⟧ − (n·⟦u⟧) n)) / ℓ, the force F = A · traction on j and
    // −F on i, moments r × (±F).
    let (xi, xj, c) = (
        DVec3::ZERO,
        DVec3::new(1.0, 2.0, 2.0),
        DVec3::new(0.5, 1.2, 0.9),
    );
    let (ri, rj) = (c - xi, c - xj);
    let v = |k: usize| DVec3::new(u[k], u[k + 1], u[k + 2]);
    let jump = v(6) + v(9).cross(rj) - v(0) - v(3).cross(ri);
    let (len, n) = (3.0, (xj - xi) / 3.0);
    let dn = n.dot(jump);
    let force = 0.02 * (E_N * dn * n + E_T * (jump - dn * n)) / len;
    let expected = [-force, -ri.cross(force), force, rj.cross(force)];
    let scale = force.length();
    for (k, e) in expected.iter().enumerate() {
        let got = DVec3::new(f[3 * k], f[3 * k + 1], f[3 * k + 2]);
        assert!(
            (got - *e).length() < 1e-12 * scale,
            "block {k}: {got} vs {e} (|F| = {scale:e} N)"
        );
    }
    // The normal traction is e_n ε_N, and the stored energy ½ A ℓ σ·ε.
    assert!((dom.sigma[0][0] - E_N * dn / len).abs() < 1e-9 * E_N * dn.abs() / len);
    let e_t2 = (jump - dn * n).length_squared() / (len * len);
    let stored = 0.5 * 0.02 * len * (E_N * (dn / len).powi(2) + E_T * e_t2);
    let e = dom.stored_energy(&u);
    assert!((e - stored).abs() < 1e-12 * stored, "{e} vs {stored}");
}

#[test]
fn internal_forces_are_the_gradient_of_the_stored_energy() {
    // f_int enters as a = M⁻¹(f_ext − f_int): it is +∂E/∂u, so the force the facets exert on
    // the particles, −f_int, is minus the gradient of the stored energy. Checked by central
    // differences (exact up to round-off for this quadratic energy) on two tets with
    // rotations, every DOF displaced.
    let mdl = model(
        Tets {
            area: 0.1,
            rotations: true,
        }
        .mesh(),
        Spring::new(E_N, E_T, 2500.0),
    );
    let mut dom = Domain::whole(&mdl);
    let n = dom.n_dofs();
    assert_eq!(n, 30);
    let u = wiggle(n, 7, 1e-4);
    let mut f = vec![0.0; n];
    dom.internal_forces(&u, 0.0, &mut f);
    let fmax = f.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(fmax > 0.0);
    let mut scratch = vec![0.0; n];
    let mut energy = |v: &[f64]| {
        dom.internal_forces(v, 0.0, &mut scratch);
        dom.stored_energy(v)
    };
    let h = 1e-7;
    for k in 0..n {
        let (mut up, mut dn) = (u.clone(), u.clone());
        up[k] += h;
        dn[k] -= h;
        let grad = (energy(&up) - energy(&dn)) / (2.0 * h);
        assert!(
            (grad - f[k]).abs() < 1e-6 * fmax,
            "DOF {k}: dE/du = {grad:e}, f_int = {:e}",
            f[k]
        );
    }
}

#[test]
fn forces_and_energy_are_the_same_bits_on_1_2_and_3_threads() {
    // Long enough for the parallel assembly path.
    let n = PARALLEL_MIN_FACETS + 2001;
    let mdl = model(
        Chain::new(n, 0.01, 1e-4).mesh(),
        Spring::new(E_N, E_T, 2500.0),
    );
    assert!(mdl.facets.len() >= PARALLEL_MIN_FACETS);
    let u = wiggle(3 * n, 11, 1e-5);
    let on = |threads: usize| {
        let exec = Exec::with_threads(threads).unwrap();
        assert_eq!(exec.threads(), threads);
        let mut dom = Domain::whole(&mdl);
        let mut f = vec![0.0; dom.n_dofs()];
        let e = exec.install(|| {
            dom.internal_forces(&u, 0.0, &mut f);
            dom.stored_energy(&u)
        });
        (f, e)
    };
    let (f1, e1) = on(1);
    assert!(f1.iter().any(|x| *x != 0.0) && e1 > 0.0);
    for threads in [2, 3] {
        let (f, e) = on(threads);
        assert_eq!(
            e.to_bits(),
            e1.to_bits(),
            "stored energy on {threads} threads"
        );
        if let Some(k) = f
            .iter()
            .zip(&f1)
            .position(|(a, b)| a.to_bits() != b.to_bits())
        {
            panic!("f_int[{k}] on {threads} threads: {:e} vs {:e}", f[k], f1[k]);
        }
    }
}
