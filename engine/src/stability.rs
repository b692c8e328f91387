//! Stable time step of central difference, Δt_crit = 2/ω_max (DESIGN §7).
//!
//! - [`gershgorin`]: a guaranteed bound. ω²_max ≤ max_a Σ_b |K_ab| / √(M_a M_b), the
//!   Gershgorin bound of the symmetric M^{-½} K M^{-½}, over all DOFs (six per particle with
//!   rotations), with K assembled from each facet's 12×12 elastic stiffness
//!   K_f = (A/ℓ) Bᵀ C B, B = [−I, [r_i]×, I, −[r_j]×], C = E_N nnᵀ + E_T (mmᵀ + llᵀ).
//!   Prescribed DOFs are excluded (they do not oscillate).
//! - [`power_iteration`]: ω²_max estimated by power iteration on M^{-½} K M^{-½}; it
//!   approaches ω²_max from below, so its step is optimistic and needs a safety factor.

use crate::model::{Domain, FacetSet};
use crate::rng::SplitMix64;
use glam::DVec3;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Seed of the power iteration's start vector.
const START_SEED: u64 = 0x9E37_79B9_7F4A_7C15;

/// A stable-step estimate.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StableStep {
    /// Δt = 2/ω [s].
    pub dt: f64,
    /// ω²_max estimate [1/s²].
    pub omega2: f64,
    /// Model id of the particle whose DOF controls the estimate.
    pub particle: u32,
}

/// The 3×12 jump operator of a facet: ⟦u⟧ = B q with q = (u_i, θ_i, u_j, θ_j) [m per m or
/// rad].
pub type JumpOperator = SMatrix<f64, 3, 12>;

/// The 12×12 elastic stiffness of a facet [N/m, N, N·m], DOF order (u_i, θ_i, u_j, θ_j).
pub type FacetStiffness = SMatrix<f64, 12, 12>;

/// The cross-product matrix [r]×, with [r]× θ = r × θ.
fn skew(r: DVec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// The jump operator B = [−I, [r_i]×, I, −[r_j]×] of facet `k` of `f` (−θ_i × r_i = [r_i]× θ_i).
pub fn jump_operator(f: &FacetSet, k: usize) -> JumpOperator {
    let mut b = JumpOperator::zeros();
    b.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::from_diagonal_element(-1.0));
    b.fixed_view_mut::<3, 3>(0, 3).copy_from(&skew(f.ri[k]));
    b.fixed_view_mut::<3, 3>(0, 6)
        .copy_from(&Matrix3::identity());
    b.fixed_view_mut::<3, 3>(0, 9).copy_from(&-skew(f.rj[k]));
    b
}

/// The elastic stiffness K_f = (A/ℓ) Bᵀ C B of facet `k` of `f`, with
/// C = E_N nnᵀ + E_T (mmᵀ + llᵀ) from the normal and tangential moduli `en`, `et` [Pa].
pub fn facet_stiffness(f: &FacetSet, k: usize, en: f64, et: f64) -> FacetStiffness {
    let (n, m) = (f.n[k], f.m[k]);
    let l = n.cross(m);
    let c = Matrix3::from_fn(|r, s| en * n[r] * n[s] + et * (m[r] * m[s] + l[r] * l[s]));
    let b = jump_operator(f, k);
    (b.transpose() * (c * b)) * (f.area[k] / f.length[k])
}

/// Map facet-local DOF `a` (0..12) to the domain's flat DOF index, or None for rotations of a
/// translational mesh.
fn dof_index(d: &Domain, k: usize, a: usize) -> Option<usize> {
    let p = if a < 6 { d.facets.i[k] } else { d.facets.j[k] } as usize;
    let local = a % 6;
    if local >= d.ndof {
        None
    } else {
        Some(p * d.ndof + local)
    }
}

fn prescribed_mask(d: &Domain) -> Vec<bool> {
    let mut free = vec![true; d.n_dofs()];
    for p in &d.prescribed {
        free[p.dof] = false;
    }
    free
}

/// Per-DOF Gershgorin row bounds Σ_b |K_ab| / √(M_a M_b) [1/s²] of a domain.
///
/// Each row is summed over the facets in domain order, and within a facet over b in order.
/// The rows are shared among parallel tasks by contiguous particle blocks: a task visits every
/// facet and keeps the terms of its own rows (a facet between two blocks has its stiffness
/// built by both), so every row has the same terms in the same order, the same bits for any
/// thread count or block split.
pub fn gershgorin_rows(d: &Domain) -> Vec<f64> {
    use rayon::prelude::*;
    let free = prescribed_mask(d);
    let mut rows = vec![0.0; d.n_dofs()];
    let n = d.n_particles().max(1);
    let blocks = if d.facets.len() < crate::model::PARALLEL_MIN_FACETS {
        1
    } else {
        rayon::current_num_threads()
    };
    let per = n.div_ceil(blocks) * d.ndof;
    rows.par_chunks_mut(per).enumerate().for_each(|(c, block)| {
        let (lo, hi) = (c * per, c * per + block.len());
        let (plo, phi) = (lo / d.ndof, hi / d.ndof);
        let mine = |p: u32| (plo..phi).contains(&(p as usize));
        for r in &d.ranges {
            let em = d.materials[r.material].elastic_moduli();
            for k in r.start..r.end {
                if !mine(d.facets.i[k]) && !mine(d.facets.j[k]) {
                    continue;
                }
                let kf = facet_stiffness(&d.facets, k, em.normal, em.tangential);
                for a in 0..12 {
                    let Some(ia) = dof_index(d, k, a) else {
                        continue;
                    };
                    if ia < lo || ia >= hi || !free[ia] {
                        continue;
                    }
                    let row = &mut block[ia - lo];
                    for (b, &kab) in kf.row(a).iter().enumerate() {
                        let Some(ib) = dof_index(d, k, b) else {
                            continue;
                        };
                        // A zero entry adds nothing (and must not add 0/0 = NaN when the
                        // mass product underflows).
                        if !free[ib] || kab == 0.0 {
                            continue;
                        }
                        *row += kab.abs() / (d.mass[ia] * d.mass[ib]).sqrt();
                    }
                }
            }
        }
    });
    rows
}

/// Guaranteed stable step of a domain (Gershgorin).
pub fn gershgorin(d: &Domain) -> StableStep {
    bound_of(d, &gershgorin_rows(d))
}

/// The Gershgorin stable step from the row bounds `rows` of [`gershgorin_rows`].
fn bound_of(d: &Domain, rows: &[f64]) -> StableStep {
    let (arg, &w2) = rows
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap_or((0, &0.0));
    StableStep {
        dt: if w2 > 0.0 {
            2.0 / w2.sqrt()
        } else {
            f64::INFINITY
        },
        omega2: w2,
        particle: d.global.get(arg / d.ndof).copied().unwrap_or(0),
    }
}

/// Why a guaranteed stable step cannot be used to check or choose a step: the bound of a
/// model with valid numbers is a positive, finite, normal number (or infinite only when no
/// facet acts on a free DOF).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BoundError {
    /// ω² is NaN on some DOF.
    #[error("its guaranteed stable step is not a number (ω² = NaN on a DOF of particle {particle}): a stiffness or a mass of the model is not finite")]
    NotANumber {
        /// Model id of the particle.
        particle: u32,
    },
    /// ω² overflows (or the step is below the smallest normal number): the step is 0.
    #[error("its guaranteed stable step is {} s (ω² = {omega2:e} 1/s² at particle {particle}): the stiffness over the mass overflows; a modulus, a density or a mesh size in a wrong unit?", crate::validate::num(*dt))]
    Zero {
        /// The bound [s].
        dt: f64,
        /// ω² [1/s²].
        omega2: f64,
        /// Model id of the particle.
        particle: u32,
    },
    /// ω² = 0 although facets act on free DOFs: their stiffness underflows.
    #[error("its guaranteed stable step is infinite (ω² = 0) although {facets} facets act on its free DOFs: their stiffness over the mass underflows; a modulus, a density or a mesh size in a wrong unit?")]
    Infinite {
        /// Facets with at least one free DOF.
        facets: usize,
    },
}

/// The guaranteed (Gershgorin) stable step of a domain, refused when it cannot be used: NaN,
/// zero (ω² overflows, or the step is not a normal number), or infinite while facets act on
/// free DOFs (their stiffness underflows). A domain whose facets touch no free DOF (all
/// prescribed, or no facet) has nothing to oscillate: its bound is infinite and accepted.
pub fn guaranteed(d: &Domain) -> Result<StableStep, BoundError> {
    let rows = gershgorin_rows(d);
    let particle = |dof: usize| d.global.get(dof / d.ndof).copied().unwrap_or(0);
    if let Some(k) = rows.iter().position(|w| w.is_nan()) {
        return Err(BoundError::NotANumber {
            particle: particle(k),
        });
    }
    let g = bound_of(d, &rows);
    if g.omega2 == 0.0 {
        let free = prescribed_mask(d);
        let facets = (0..d.facets.len())
            .filter(|&k| (0..12).any(|a| dof_index(d, k, a).is_some_and(|i| free[i])))
            .count();
        return if facets == 0 {
            Ok(g)
        } else {
            Err(BoundError::Infinite { facets })
        };
    }
    if !g.dt.is_normal() {
        return Err(BoundError::Zero {
            dt: g.dt,
            omega2: g.omega2,
            particle: g.particle,
        });
    }
    Ok(g)
}

/// Per-particle guaranteed stable step [s] (the smallest over its DOFs), local numbering.
pub fn local_steps(d: &Domain) -> Vec<f64> {
    let rows = gershgorin_rows(d);
    rows.chunks(d.ndof)
        .map(|r| {
            let w2 = r.iter().copied().fold(0.0, f64::max);
            if w2 > 0.0 {
                2.0 / w2.sqrt()
            } else {
                f64::INFINITY
            }
        })
        .collect()
}

/// Per *model* particle: the guaranteed stable step [s] of [`local_steps`] on the whole model
/// (the smallest over the particle's DOFs; infinite for a particle no facet touches).
pub fn particle_steps(model: &crate::model::Model) -> Vec<f64> {
    let d = Domain::whole(model);
    let mut out = vec![f64::INFINITY; model.n_particles()];
    for (&p, s) in d.global.iter().zip(local_steps(&d)) {
        out[p as usize] = s;
    }
    out
}

/// y = M^{-½} K M^{-½} x over free DOFs (elastic stiffness), with `sq` = M^{-½} per DOF.
fn apply(d: &Domain, free: &[bool], sq: &[f64], x: &[f64], y: &mut [f64]) {
    y.fill(0.0);
    let f = &d.facets;
    for r in &d.ranges {
        let em = d.materials[r.material].elastic_moduli();
        for k in r.start..r.end {
            let b = jump_operator(f, k);
            let idx: [Option<usize>; 12] =
                std::array::from_fn(|a| dof_index(d, k, a).filter(|&i| free[i]));
            let q = SVector::<f64, 12>::from_fn(|a, _| idx[a].map_or(0.0, |i| x[i] * sq[i]));
            let jump = b * q;
            let (n, m) = (f.n[k], f.m[k]);
            let l = n.cross(m);
            let j = DVec3::new(jump.x, jump.y, jump.z);
            let t = (n * (em.normal * n.dot(j))
                + m * (em.tangential * m.dot(j))
                + l * (em.tangential * l.dot(j)))
                * (f.area[k] / f.length[k]);
            let force = b.transpose() * Vector3::new(t.x, t.y, t.z);
            for (a, i) in idx.iter().enumerate() {
                if let Some(i) = *i {
                    y[i] += sq[i] * force[a];
                }
            }
        }
    }
}

/// Power-iteration estimate of the stable step after `iterations` iterations (deterministic
/// start vector).
pub fn power_iteration(d: &Domain, iterations: usize) -> StableStep {
    let n = d.n_dofs();
    let free = prescribed_mask(d);
    // Deterministic pseudo-random start.
    let mut rng = SplitMix64::new(START_SEED);
    let mut x: Vec<f64> = (0..n)
        .map(|i| {
            let r = rng.uniform() - 0.5;
            if free[i] {
                r
            } else {
                0.0
            }
        })
        .collect();
    let sq: Vec<f64> = d.mass.iter().map(|m| 1.0 / m.sqrt()).collect();
    let mut y = vec![0.0; n];
    let mut lambda = 0.0;
    let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
    let nx = norm(&x).max(1e-300);
    x.iter_mut().for_each(|a| *a /= nx);
    for _ in 0..iterations.max(1) {
        apply(d, &free, &sq, &x, &mut y);
        lambda = x.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>();
        let ny = norm(&y);
        if ny == 0.0 {
            break;
        }
        for (a, b) in x.iter_mut().zip(&y) {
            *a = b / ny;
        }
    }
    let arg = x
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .map_or(0, |p| p.0);
    StableStep {
        dt: if lambda > 0.0 {
            2.0 / lambda.sqrt()
        } else {
            f64::INFINITY
        },
        omega2: lambda,
        particle: d.global.get(arg / d.ndof.max(1)).copied().unwrap_or(0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{facet_frame, jump_at};
    use crate::rng::SplitMix64;

    /// One facet between particles at `xi`, `xj`, centroid `xc`, area `a`.
    fn facet(xi: DVec3, xj: DVec3, xc: DVec3, a: f64) -> FacetSet {
        let n = (xj - xi).normalize();
        let (m, _) = facet_frame(n);
        FacetSet {
            i: vec![0],
            j: vec![1],
            n: vec![n],
            m: vec![m],
            area: vec![a],
            length: vec![(xj - xi).length()],
            ri: vec![xc - xi],
            rj: vec![xc - xj],
            centroid: vec![xc],
            tet: vec![crate::mesh::NO_TET],
            model_id: vec![0],
        }
    }

    fn sample() -> (FacetSet, DVec3, DVec3) {
        let (xi, xj) = (DVec3::new(0.1, -0.2, 0.3), DVec3::new(1.3, 0.4, -0.2));
        let xc = 0.5 * (xi + xj) + DVec3::new(0.05, -0.1, 0.08);
        (facet(xi, xj, xc, 0.02), xi, xj)
    }

    #[test]
    fn jump_operator_is_the_kinematic_jump() {
        let (f, _, _) = sample();
        let b = jump_operator(&f, 0);
        let mut rng = SplitMix64::new(11);
        for _ in 0..20 {
            let q: [f64; 12] = std::array::from_fn(|_| rng.symmetric());
            let bq = b * SVector::<f64, 12>::from_row_slice(&q);
            let d = jump_at::<6>(&q, 0, 6, f.ri[0], f.rj[0]);
            for (x, y) in [(bq.x, d.x), (bq.y, d.y), (bq.z, d.z)] {
                assert!((x - y).abs() <= 1e-15, "B q = {x}, kinematics {y}");
            }
        }
    }

    #[test]
    fn facet_stiffness_is_symmetric_and_rigid_motions_are_free() {
        let (f, xi, xj) = sample();
        let (en, et) = (30e9, 7.5e9);
        let k = facet_stiffness(&f, 0, en, et);
        let scale = en * f.area[0] / f.length[0];
        assert!((k - k.transpose()).abs().max() <= 1e-12 * scale);
        // A rigid motion u(x) = a + ω × x, θ = ω, stores no energy: K q = 0.
        let (a, w) = (DVec3::new(0.3, -0.7, 0.2), DVec3::new(-0.4, 0.1, 0.9));
        let (ui, uj) = (a + w.cross(xi), a + w.cross(xj));
        let q = SVector::<f64, 12>::from_iterator([ui, w, uj, w].iter().flat_map(|v| v.to_array()));
        assert!(
            (k * q).abs().max() <= 1e-9 * scale,
            "{}",
            (k * q).abs().max()
        );
        // A pure normal opening δ along n gives the force E_N A/ℓ δ on j, −that on i.
        let n = f.n[0];
        let q = SVector::<f64, 12>::from_iterator(
            [DVec3::ZERO, DVec3::ZERO, n * 1e-3, DVec3::ZERO]
                .iter()
                .flat_map(|v| v.to_array()),
        );
        let fq = k * q;
        let fj = DVec3::new(fq[6], fq[7], fq[8]);
        let fi = DVec3::new(fq[0], fq[1], fq[2]);
        assert!((fj - n * (scale * 1e-3)).length() <= 1e-9 * scale * 1e-3);
        assert!((fi + fj).length() <= 1e-9 * scale * 1e-3);
    }
}
