//! Shared test helpers: a static elastic solve of a prism under uniaxial strain.
#![allow(dead_code)]

use glam::{DMat4, DVec3, DVec4};
use ldpm_elastic::Elastic;
use ldpm_engine::build;
use ldpm_engine::mesh::MeshData;
use ldpm_engine::model::Domain;
use ldpm_test_support::solve::{facet_diagonal, solve_prescribed, Solution};
use std::sync::Arc;

/// Affine estimates of an elastic LDPM lattice: (E / E0, ν).
pub fn affine(alpha: f64) -> (f64, f64) {
    (
        (2.0 + 3.0 * alpha) / (4.0 + alpha),
        (1.0 - alpha) / (4.0 + alpha),
    )
}

/// Result of [`uniaxial`].
#[derive(Debug, Clone, Copy)]
pub struct Apparent {
    /// Apparent Young's modulus [Pa].
    pub e: f64,
    /// Apparent Poisson's ratio [-].
    pub nu: f64,
    /// BiCGSTAB iterations.
    pub iterations: usize,
    /// Final relative residual.
    pub residual: f64,
}

/// Static solve: the prism [lo, hi] loaded along x by prescribed normal displacements on the
/// faces x = lo.x (0) and x = hi.x (ε L), lateral faces free; rigid modes removed by fixing
/// u_y, u_z of one node and u_z of another on the x = lo.x face. Matrix-free: the static
/// solver of ldpm-test-support (Jacobi-preconditioned BiCGSTAB) with `Domain::internal_forces`
/// as K·u. Returns E = σ/ε with σ the reaction over the nominal cross-section, and ν from a
/// least-squares fit of the lateral displacements.
pub fn uniaxial(mesh: MeshData, e0: f64, alpha: f64) -> Apparent {
    let x = mesh.particles.position.clone();
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in &x {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let ext = hi - lo;
    let tol = 1e-9 * ext.max_element();
    let model = build::single_material(
        mesh,
        "Elastic",
        Arc::new(Elastic {
            e0,
            alpha,
            density: 2400.0,
        }),
    )
    .expect("model");
    let mut dom = Domain::whole(&model);
    // The domain's own (Morton) numbering from here on.
    let x = dom.x0.clone();
    let n = dom.n_particles();
    assert_eq!(n, x.len(), "every particle must have facets");
    let ndof = 6 * n;
    let eps = 1e-4;
    let mut fixed = vec![false; ndof];
    let mut up = vec![0.0; ndof];
    let mut far = Vec::new();
    let mut near = Vec::new();
    for (p, q) in x.iter().enumerate() {
        if (q.x - lo.x).abs() < tol {
            fixed[6 * p] = true;
            near.push(p);
        } else if (q.x - hi.x).abs() < tol {
            fixed[6 * p] = true;
            up[6 * p] = eps * ext.x;
            far.push(p);
        }
    }
    let pick = |target: DVec3| {
        *near
            .iter()
            .min_by(|&&a, &&b| {
                (x[a] - target)
                    .length()
                    .total_cmp(&(x[b] - target).length())
            })
            .unwrap()
    };
    let a = pick(lo);
    let b = pick(DVec3::new(lo.x, hi.y, lo.z));
    fixed[6 * a + 1] = true;
    fixed[6 * a + 2] = true;
    fixed[6 * b + 2] = true;
    let diag = facet_diagonal(&dom, e0, alpha * e0);
    // K v from the initial state at every product: the solver's trial vectors are not a
    // loading path, so the law's history must not advance through them.
    // (The history and the tractions, which an incremental law reads as its previous ones.)
    let (h0, s0) = (dom.history.clone(), dom.sigma.clone());
    let mut kmul = |v: &[f64], out: &mut [f64]| {
        dom.history.copy_from_slice(&h0);
        dom.sigma.copy_from_slice(&s0);
        dom.internal_forces(v, 0.0, out)
    };
    let Solution {
        x: u,
        iterations,
        residual,
    } = solve_prescribed(&mut kmul, &fixed, &up, &diag, 1e-9);
    let mut fint = vec![0.0; ndof];
    kmul(&u, &mut fint);
    let reaction: f64 = far.iter().map(|&p| fint[6 * p]).sum();
    let reaction0: f64 = near.iter().map(|&p| fint[6 * p]).sum();
    assert!(
        (reaction + reaction0).abs() < 1e-6 * reaction.abs(),
        "reactions {reaction} vs {reaction0}"
    );
    let sigma = reaction / (ext.y * ext.z);
    // Least squares u_c ≈ a + b·x: slopes ∂u_y/∂y and ∂u_z/∂z.
    let mut m = DMat4::ZERO;
    let mut ry = DVec4::ZERO;
    let mut rzv = DVec4::ZERO;
    for (k, q) in x.iter().enumerate() {
        let phi = DVec4::new(1.0, q.x - lo.x, q.y - lo.y, q.z - lo.z);
        m += DMat4::from_cols(phi * phi.x, phi * phi.y, phi * phi.z, phi * phi.w);
        ry += phi * u[6 * k + 1];
        rzv += phi * u[6 * k + 2];
    }
    let inv = m.inverse();
    let eyy = (inv * ry).z;
    let ezz = (inv * rzv).w;
    Apparent {
        e: sigma / eps,
        nu: -(eyy + ezz) / (2.0 * eps),
        iterations,
        residual,
    }
}
