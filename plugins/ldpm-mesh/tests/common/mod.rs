//! Shared test helpers: a static elastic solve of a prism under uniaxial strain.
#![allow(dead_code)]

use glam::{DMat4, DVec3, DVec4};
use ldpm_elastic::Elastic;
use ldpm_engine::build;
use ldpm_engine::mesh::MeshData;
use ldpm_engine::model::Domain;
use nalgebra::DVector;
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
    /// CG iterations.
    pub iterations: usize,
    /// Final relative residual.
    pub residual: f64,
}

/// Static solve: the prism [lo, hi] loaded along x by prescribed normal displacements on the
/// faces x = lo.x (0) and x = hi.x (ε L), lateral faces free; rigid modes removed by fixing
/// u_y, u_z of one node and u_z of another on the x = lo.x face. Matrix-free Jacobi-
/// preconditioned CG with `Domain::internal_forces` as K·u. Returns E = σ/ε with σ the
/// reaction over the nominal cross-section, and ν from a least-squares fit of the lateral
/// displacements.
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
    // Jacobi diagonal from the facet stiffness (A/ℓ)(E_T I + (E_N − E_T) n nᵀ).
    let mut diag = vec![0.0; ndof];
    let f = &dom.facets;
    let et = alpha * e0;
    for k in 0..f.len() {
        let s = f.area[k] / f.length[k];
        let d = |v: DVec3| s * (et * v.length_squared() + (e0 - et) * f.n[k].dot(v).powi(2));
        for (p, r) in [(f.i[k] as usize, f.ri[k]), (f.j[k] as usize, f.rj[k])] {
            for c in 0..3 {
                let e = DVec3::AXES[c];
                diag[6 * p + c] += d(e);
                diag[6 * p + 3 + c] += d(r.cross(e));
            }
        }
    }
    // K·v on the free DOFs (rows of fixed DOFs zeroed).
    let free = DVector::from_fn(ndof, |i, _| if fixed[i] { 0.0 } else { 1.0 });
    let mut kmul = |v: &DVector<f64>| {
        let mut out = DVector::zeros(ndof);
        dom.internal_forces(v.as_slice(), 0.0, out.as_mut_slice());
        out.component_mul(&free)
    };
    let up = DVector::from_vec(up);
    let diag = DVector::from_vec(diag);
    // Jacobi-preconditioned CG for K u = −K u_p on the free DOFs.
    let mut r = -kmul(&up);
    let bnorm = r.norm();
    let mut u = DVector::zeros(ndof);
    let mut z = r.component_div(&diag);
    let mut p = z.clone();
    let mut rz = r.dot(&z);
    let (mut it, mut rel) = (0, 1.0);
    while it < 20000 {
        let q = kmul(&p);
        let step = rz / p.dot(&q);
        u.axpy(step, &p, 1.0);
        r.axpy(-step, &q, 1.0);
        it += 1;
        rel = r.norm() / bnorm;
        if rel < 1e-9 {
            break;
        }
        z = r.component_div(&diag);
        let rz2 = r.dot(&z);
        p = &z + &p * (rz2 / rz);
        rz = rz2;
    }
    let u = (u + up).as_slice().to_vec();
    let mut fint = vec![0.0; ndof];
    dom.internal_forces(&u, 0.0, &mut fint);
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
        iterations: it,
        residual: rel,
    }
}
