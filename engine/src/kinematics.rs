//! Small-displacement kinematics of rigid particles (DESIGN §4).
//!
//! Displacement jump at the facet centroid: ⟦u⟧ = u_j + θ_j × r_j − u_i − θ_i × r_i, with
//! r = x_c − x the lever arm from the node to the centroid. Facet strains are the jump in the
//! facet frame over the edge length: ε_N = n·⟦u⟧/ℓ, ε_M = m·⟦u⟧/ℓ, ε_L = l·⟦u⟧/ℓ.

use crate::model::facets::FacetSlice;
use glam::DVec3;

/// Read the translation of particle `p` from a DOF vector with `N` values per particle.
#[inline(always)]
pub fn translation<const N: usize>(u: &[f64], p: usize) -> DVec3 {
    let b = p * N;
    DVec3::new(u[b], u[b + 1], u[b + 2])
}

/// Read the rotation vector of particle `p` (zero when `N == 3`).
#[inline(always)]
pub fn rotation<const N: usize>(u: &[f64], p: usize) -> DVec3 {
    if N == 6 {
        let b = p * N + 3;
        DVec3::new(u[b], u[b + 1], u[b + 2])
    } else {
        DVec3::ZERO
    }
}

/// Displacement jump ⟦u⟧ = u_j + θ_j × r_j − u_i − θ_i × r_i [m] of a facet whose particles'
/// DOFs (`N` values each) start at `ui` and `uj` in `u`, with lever arms `ri`, `rj`. The one
/// formula every caller uses (the force kernel and [`displacement_jump`]), so all agree to the
/// bit.
#[inline(always)]
pub fn jump_at<const N: usize>(u: &[f64], ui: usize, uj: usize, ri: DVec3, rj: DVec3) -> DVec3 {
    let a = &u[ui..ui + N];
    let b = &u[uj..uj + N];
    let mut d = DVec3::new(b[0], b[1], b[2]) - DVec3::new(a[0], a[1], a[2]);
    if N == 6 {
        d += DVec3::new(b[3], b[4], b[5]).cross(rj) - DVec3::new(a[3], a[4], a[5]).cross(ri);
    }
    d
}

/// Facet strains [ε_N, ε_M, ε_L] = [n·d, m·d, l·d]/ℓ of the jump `d` in the frame (n, m, l).
#[inline(always)]
pub fn strain_of_jump(d: DVec3, n: DVec3, m: DVec3, l: DVec3, length: f64) -> [f64; 3] {
    let inv = 1.0 / length;
    [n.dot(d) * inv, m.dot(d) * inv, l.dot(d) * inv]
}

/// Displacement jump ⟦u⟧ [m] of facet `k` of `g`.
#[inline(always)]
pub fn displacement_jump<const N: usize>(g: &FacetSlice<'_>, k: usize, u: &[f64]) -> DVec3 {
    let (i, j) = (g.i[k] as usize, g.j[k] as usize);
    jump_at::<N>(u, i * N, j * N, g.ri[k], g.rj[k])
}

/// Facet strains [ε_N, ε_M, ε_L] of facet `k` of `g`.
#[inline(always)]
pub fn facet_strain<const N: usize>(g: &FacetSlice<'_>, k: usize, u: &[f64]) -> [f64; 3] {
    let d = displacement_jump::<N>(g, k, u);
    strain_of_jump(d, g.n[k], g.m[k], g.n[k].cross(g.m[k]), g.length[k])
}

/// A right-handed orthonormal frame (n, m, l) with n the given unit normal. The tangent m is
/// built from the coordinate axis least aligned with n, so the frame is a deterministic
/// function of n.
pub fn facet_frame(n: DVec3) -> (DVec3, DVec3) {
    let a = n.abs();
    let helper = if a.x <= a.y && a.x <= a.z {
        DVec3::X
    } else if a.y <= a.z {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let m = n.cross(helper).normalize();
    let l = n.cross(m);
    (m, l)
}

/// Signed volume of the tet (a, b, c, d) [m³].
#[inline]
pub fn tet_volume(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> f64 {
    (b - a).dot((c - a).cross(d - a)) / 6.0
}

/// Volumetric strain ε_V = (V − V0)/(3 V0) of one tet with reference node positions `x`,
/// node displacements `d` and reference volume `v0`, linearised in the displacements.
#[inline(always)]
pub fn tet_volumetric_strain(x: [DVec3; 4], d: [DVec3; 4], v0: f64) -> f64 {
    // dV = Σ_a ∂V/∂x_a · d_a with ∂V/∂x_a the outward area vector / 3.
    let [g0, g1, g2, g3] = tet_volume_gradients(x);
    let dv = g0.dot(d[0]) + g1.dot(d[1]) + g2.dot(d[2]) + g3.dot(d[3]);
    dv / (3.0 * v0)
}

/// The gradients g_a = ∂V/∂x_a [m²] of the volume of the tet with reference node positions
/// `x` (the outward area vectors of the opposite faces over 3; the terms
/// [`tet_volumetric_strain`] uses), so that ∂ε_V/∂u_a = g_a/(3 V0).
#[inline(always)]
pub fn tet_volume_gradients(x: [DVec3; 4]) -> [DVec3; 4] {
    let g1 = (x[2] - x[0]).cross(x[3] - x[0]) / 6.0;
    let g2 = (x[3] - x[0]).cross(x[1] - x[0]) / 6.0;
    let g3 = (x[1] - x[0]).cross(x[2] - x[0]) / 6.0;
    [-(g1 + g2 + g3), g1, g2, g3]
}

/// Add the nodal forces of the volumetric stress resultants `tet_sum` (S_t = Σ_f A_f ℓ_f
/// t_V,f [N·m] per tet) to the internal forces `f` (`n` DOFs per particle): node a of tet t
/// gets S_t ∂ε_V/∂u_a = S_t g_a/(3 V0) on its translations, the gradient of Σ_t S_t ε_V,t.
/// Serial, in tet order then node order: the same bits for any thread count. Tets with
/// S_t = 0 are skipped.
pub fn add_volumetric_forces(
    n: usize,
    x0: &[DVec3],
    tets: &[[u32; 4]],
    v0: &[f64],
    tet_sum: &[f64],
    f: &mut [f64],
) {
    for ((nodes, &v), &s) in tets.iter().zip(v0).zip(tet_sum) {
        if s == 0.0 {
            continue;
        }
        let g = tet_volume_gradients(nodes.map(|p| x0[p as usize]));
        let c = s / (3.0 * v);
        for (&p, ga) in nodes.iter().zip(g) {
            let b = p as usize * n;
            f[b] += c * ga.x;
            f[b + 1] += c * ga.y;
            f[b + 2] += c * ga.z;
        }
    }
}

/// Volumetric strain ε_V = (V − V0)/(3 V0) of every tet, at displacement `u` (`n` DOFs per
/// particle), linearised in u.
pub fn volumetric_strains(
    n: usize,
    x0: &[DVec3],
    tets: &[[u32; 4]],
    v0: &[f64],
    u: &[f64],
    out: &mut [f64],
) {
    for (t, nodes) in tets.iter().enumerate() {
        out[t] = tet_strain_at(n, x0, nodes, v0[t], u);
    }
}

/// ε_V of one tet of nodes `nodes` and reference volume `v0` [m³] at displacement `u`: the
/// one expression of [`volumetric_strains`] and [`volumetric_strains_of`] (so both give the
/// same bits for a tet).
#[inline(always)]
fn tet_strain_at(n: usize, x0: &[DVec3], nodes: &[u32; 4], v0: f64, u: &[f64]) -> f64 {
    let x = nodes.map(|p| x0[p as usize]);
    let d = nodes.map(|p| {
        let b = p as usize * n;
        DVec3::new(u[b], u[b + 1], u[b + 2])
    });
    tet_volumetric_strain(x, d, v0)
}

/// [`volumetric_strains`] of the tets `which` only (indices into `tets`, ascending, each
/// once), written to their places in `out` (one value per tet of `tets`; the others are left
/// as they are): a distributed rank's tets. The same bits as [`volumetric_strains`] for each
/// of them. Allocates nothing.
pub fn volumetric_strains_of(
    n: usize,
    x0: &[DVec3],
    tets: &[[u32; 4]],
    v0: &[f64],
    u: &[f64],
    which: &[u32],
    out: &mut [f64],
) {
    for &t in which {
        let t = t as usize;
        out[t] = tet_strain_at(n, x0, &tets[t], v0[t], u);
    }
}

/// Tets per parallel task of [`volumetric_strains_par`]: small enough that the dog-bone's fine
/// level (about 3 900 tets) is shared by two threads. Every tet is independent: the same bits
/// for any task size.
const TET_CHUNK: usize = 512;

/// [`volumetric_strains`] on the rayon pool: every tet is independent, so the result is the
/// same bits for any thread count.
pub fn volumetric_strains_par(
    n: usize,
    x0: &[DVec3],
    tets: &[[u32; 4]],
    v0: &[f64],
    u: &[f64],
    out: &mut [f64],
) {
    use rayon::prelude::*;
    out.par_chunks_mut(TET_CHUNK)
        .enumerate()
        .for_each(|(c, o)| {
            let a = c * TET_CHUNK;
            let b = a + o.len();
            volumetric_strains(n, x0, &tets[a..b], &v0[a..b], u, o);
        });
}

/// [`volumetric_strains_of`] on the rayon pool, in the blocks of [`volumetric_strains_par`]
/// (each block's share of `which` found by bisection, `which` ascending): every tet is
/// independent, so the same bits for any thread count. Allocates nothing.
pub fn volumetric_strains_of_par(
    n: usize,
    x0: &[DVec3],
    tets: &[[u32; 4]],
    v0: &[f64],
    u: &[f64],
    which: &[u32],
    out: &mut [f64],
) {
    use rayon::prelude::*;
    out.par_chunks_mut(TET_CHUNK)
        .enumerate()
        .for_each(|(c, o)| {
            let a = c * TET_CHUNK;
            let b = a + o.len();
            let lo = which.partition_point(|&t| (t as usize) < a);
            let hi = lo + which[lo..].partition_point(|&t| (t as usize) < b);
            for &t in &which[lo..hi] {
                let t = t as usize;
                o[t - a] = tet_strain_at(n, x0, &tets[t], v0[t], u);
            }
        });
}
