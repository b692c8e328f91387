//! Facet constitutive laws.
//!
//! A material author implements the small trait [`Material`]: a pure point-wise law that maps
//! the facet strain (ε_N, ε_M, ε_L) to the facet traction (σ_N, σ_M, σ_L), updating a fixed
//! number of history values. The engine turns every `Material` into a [`MaterialKernel`] by a
//! blanket implementation: a monomorphised loop over a chunk of contiguous facets that reads the
//! particle DOFs from a small slot buffer, computes the strains (§4 kinematics), calls the law
//! and accumulates the facet forces into the slots ([`MaterialKernel::update_chunk`]). There
//! is one dynamic call per chunk of facets, never one per facet.
//!
//! A law whose stored energy depends on the tet volumetric strain ε_V (Polymer) says so with
//! [`Material::has_volumetric_stress`] and gives t_V = ∂ψ/∂ε_V with
//! [`Material::volumetric_stress`]; the fused kernel then writes A ℓ t_V of every facet, the
//! domain sums them per tet and puts the resultant on the tet's four nodes, so the internal forces are the gradient of the total
//! stored energy. Other laws (the default) cost nothing extra.

use crate::kinematics::{facet_strain, jump_at, strain_of_jump};
use crate::model::facets::FacetSlice;

/// Elastic stiffnesses of a facet law [Pa], used for stable-step estimates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElasticModuli {
    /// Normal modulus E_N [Pa].
    pub normal: f64,
    /// Tangential modulus E_T [Pa].
    pub tangential: f64,
}

/// What a law is told about one facet at one update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FacetPoint {
    /// Facet strains [ε_N, ε_M, ε_L] at the new state [-].
    pub strain: [f64; 3],
    /// Volumetric strain ε_V of the facet's tet at the new state [-] (0 without tets).
    pub volumetric_strain: f64,
    /// Edge length ℓ [m].
    pub length: f64,
    /// Time step of the update [s] (for rate-dependent laws).
    pub dt: f64,
    /// The traction [σ_N, σ_M, σ_L] [Pa] this facet's last update returned, zero before the
    /// first: what an incremental law adds its increment to, so that it need not keep a copy
    /// in its history. The engine passes the domain's `sigma` of the facet (restored with the
    /// history by checkpoints and by integrators that roll a subdomain back); laws that do not
    /// need it ignore it.
    pub previous_stress: [f64; 3],
}

/// A facet constitutive law.
///
/// Verbs: [`Material::stress`] updates; everything else only reads.
pub trait Material: Send + Sync + 'static {
    /// Elastic normal and tangential moduli [Pa] (initial stiffness, for stability).
    fn elastic_moduli(&self) -> ElasticModuli;
    /// Mass density [kg/m³] of the particles this material is assigned to.
    fn density(&self) -> f64;
    /// Number of `f64` history values per facet; 0 means no history is allocated.
    fn history_len(&self) -> usize {
        0
    }
    /// Initialise the history of one facet of edge length `length` [m].
    fn init_history(&self, _length: f64, _history: &mut [f64]) {}
    /// True when the law reads the tet volumetric strain (the engine then computes it).
    fn uses_volumetric_strain(&self) -> bool {
        false
    }
    /// True when the stored energy ψ depends on the tet volumetric strain ε_V, so that the law
    /// has a volumetric stress t_V = ∂ψ/∂ε_V ([`Material::volumetric_stress`]) that the
    /// engine applies to the four nodes of the facet's tet. Such a law must also return true
    /// from [`Material::uses_volumetric_strain`]. The default: false (ψ does not depend on
    /// ε_V; a law may still read ε_V, e.g. in a yield boundary, as DamageLattice does).
    ///
    /// The engine's internal forces are then the gradient of the total stored energy
    /// W = Σ_f A_f ℓ_f ψ_f(ε_f, ε_V(tet_f)): the facet force carries the traction
    /// [`Material::stress`] returns, t = ∂ψ/∂ε, and each tet t adds
    /// S_t = Σ_{facets f of t} A_f ℓ_f t_V,f times ∂ε_V/∂x_a = g_a/(3V0) to its nodes a
    /// (DESIGN §4–5).
    fn has_volumetric_stress(&self) -> bool {
        false
    }
    /// The new traction [σ_N, σ_M, σ_L] [Pa] at the strain in `point`; updates `history`.
    /// It is the traction the facet force carries, the work conjugate of the facet strain
    /// (∂ψ/∂ε for an elastic law).
    fn stress(&self, point: &FacetPoint, history: &mut [f64]) -> [f64; 3];
    /// Whether the force kernel hands this law its facets in blocks
    /// ([`Material::stress_block`]: the block's strains, the law on the block, then the
    /// forces) instead of one at a time (strains, [`Material::stress`], forces per facet). A
    /// law that overrides `stress_block` to gain from it says true; for the others the
    /// facet-at-a-time loop is faster (a light law like Elastic loses a third of its rate
    /// through the block's extra copies). The default: false. The same bits either way.
    fn stress_in_blocks(&self) -> bool {
        false
    }
    /// The new tractions of a block of facets (at most [`FACET_BLOCK`] of them, consecutive in
    /// the chunk): `out[k]` for `points[k]`, whose history is
    /// `history[k * history_len()..(k + 1) * history_len()]`. The force kernel calls this, not
    /// [`Material::stress`], for a law with [`Material::stress_in_blocks`], so that the law may
    /// order the work *across* the facets of a block
    /// (e.g. the facets that need an expensive branch in a loop of their own, which the
    /// processor overlaps better than a loop that mixes branches). Each facet must get the
    /// very bits [`Material::stress`] gives it. The default calls [`Material::stress`] per
    /// facet in order.
    #[inline(always)]
    fn stress_block(&self, points: &[FacetPoint], history: &mut [f64], out: &mut [[f64; 3]]) {
        let h = self.history_len();
        for (k, (p, o)) in points.iter().zip(out.iter_mut()).enumerate() {
            *o = self.stress(p, &mut history[k * h..(k + 1) * h]);
        }
    }
    /// The volumetric stress t_V [Pa] of a law with [`Material::has_volumetric_stress`]: the
    /// work conjugate of the tet volumetric strain (∂ψ/∂ε_V for an elastic law), at the state
    /// the last [`Material::stress`] call returned (`stress`) and left in `history`. The
    /// default: 0.
    fn volumetric_stress(&self, _stress: [f64; 3], _history: &[f64]) -> f64 {
        0.0
    }
    /// Recoverable (elastic) energy per unit volume [J/m³] at this state. The default, ½σ·ε, is
    /// right for elastic and secant-damage laws; laws with plastic strain override it.
    fn stored_energy_density(&self, strain: [f64; 3], stress: [f64; 3], _history: &[f64]) -> f64 {
        0.5 * (strain[0] * stress[0] + strain[1] * stress[1] + strain[2] * stress[2])
    }
    /// Damage in [0, 1] for output (0: intact).
    fn damage(&self, _history: &[f64]) -> f64 {
        0.0
    }
    /// Crack opening [m] for output: the inelastic part of the displacement jump.
    fn crack_opening(&self, _point: &FacetPoint, _stress: [f64; 3], _history: &[f64]) -> f64 {
        0.0
    }
    /// The long-facet strength reduction of a softening law, if it has one: facets at least
    /// [`LongFacets::threshold`] long get a reduced tensile strength so that their softening
    /// does not snap back and they still dissipate the fracture energy (`ldpm check` counts
    /// them). The default: none.
    fn long_facets(&self) -> Option<LongFacets> {
        None
    }
}

/// A law's long-facet strength reduction ([`Material::long_facets`]): a facet of length
/// ℓ ≥ `threshold` has the tensile strength `strength` · √(`threshold`/ℓ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LongFacets {
    /// Shortest facet length that is reduced, χ times the law's characteristic length [m].
    pub threshold: f64,
    /// The unreduced tensile strength σ_t [Pa].
    pub strength: f64,
    /// How the law names the threshold, e.g. "0.99 l_F".
    pub name: &'static str,
}

impl LongFacets {
    /// The tensile strength [Pa] of a facet of length `length` [m].
    pub fn strength_at(&self, length: f64) -> f64 {
        if length < self.threshold {
            self.strength
        } else {
            self.strength * (self.threshold / length).sqrt()
        }
    }
}

/// Per-facet output fields of one range.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FacetFields {
    /// Damage in [0, 1].
    pub damage: f64,
    /// Crack opening [m].
    pub crack_opening: f64,
}

/// One assembly chunk of facets (DESIGN §9): a contiguous run of facets of one material range
/// and the particles they touch, numbered locally as *slots* in the order first seen. The
/// engine gathers the slots' DOFs into `u` before the call, and sums the slots' forces into
/// the particles afterwards in a fixed order, so the kernel streams over the facet arrays and
/// touches particle data only in this small, cache-resident buffer.
#[derive(Clone, Copy, Debug)]
pub struct Chunk<'a> {
    /// Geometry of the chunk's facets (`i`, `j` are the domain's particle ids; the kernel
    /// uses `slots`).
    pub facets: FacetSlice<'a>,
    /// Slots of each facet's particles i and j.
    pub slots: &'a [[u16; 2]],
    /// DOFs of the slots, `ndof` values per slot.
    pub u: &'a [f64],
    /// Volumetric strain per tet (indexed by `facets.tet`).
    pub eps_v: &'a [f64],
    /// Time step of the update [s].
    pub dt: f64,
}

/// What the engine calls: a chunk of facets at a time. Implemented for every [`Material`];
/// not meant to be implemented by hand.
pub trait MaterialKernel: Material {
    /// The fused facet kernel: strains (§4 kinematics), the law, and the facet forces of all
    /// facets of `chunk`, accumulated into the slots.
    ///
    /// Writes `sigma[k]` [Pa] and updates `history` (`history_len()` values per facet). Adds
    /// the internal force of every facet to its slots in `force` (`ndof` values per slot,
    /// zeroed by the caller): −F and −r_i×F to slot i, +F and +r_j×F to slot j, in facet
    /// order, so the sums are the same bits however chunks are spread over threads.
    ///
    /// With `energy`, also writes there the stored energy Σ A ℓ ψ [J] of the chunk's facets at
    /// the new state, summed in facet order in the same pass: the bits of
    /// [`MaterialKernel::stored_energy`] on the same facets afterwards (the ledger's stored
    /// energy costs no second pass over the facets on the steps that record it).
    ///
    /// For a law with [`Material::has_volumetric_stress`], writes A ℓ t_V [N·m] of every facet
    /// into `volumetric` (one value per facet; empty for other laws, which write nothing): the
    /// domain sums them per tet into the nodal forces of the volumetric stresses.
    #[allow(clippy::too_many_arguments)]
    fn update_chunk(
        &self,
        chunk: &Chunk<'_>,
        ndof: usize,
        history: &mut [f64],
        sigma: &mut [[f64; 3]],
        volumetric: &mut [f64],
        force: &mut [f64],
        energy: Option<&mut f64>,
    );

    /// Stored energy Σ A ℓ ψ [J] of the facets in `facets` at displacement `u`.
    fn stored_energy(
        &self,
        facets: FacetSlice<'_>,
        ndof: usize,
        u: &[f64],
        sigma: &[[f64; 3]],
        history: &[f64],
    ) -> f64;

    /// Output fields (damage, crack opening) of each facet of the range.
    #[allow(clippy::too_many_arguments)]
    fn fields(
        &self,
        facets: FacetSlice<'_>,
        ndof: usize,
        u: &[f64],
        eps_v: &[f64],
        sigma: &[[f64; 3]],
        history: &[f64],
        out: &mut [FacetFields],
    );
}

/// Add the force `f` of a facet between the slots at `bi` and `bj` (`N` DOFs each) to `force`:
/// −f on particle i and +f on j, with the moments r × f about their centres when `N` is 6.
#[inline(always)]
fn add_facet_force<const N: usize>(
    force: &mut [f64],
    bi: usize,
    bj: usize,
    f: glam::DVec3,
    ri: glam::DVec3,
    rj: glam::DVec3,
) {
    let oi = &mut force[bi..bi + N];
    oi[0] -= f.x;
    oi[1] -= f.y;
    oi[2] -= f.z;
    if N == 6 {
        let mi = ri.cross(f);
        oi[3] -= mi.x;
        oi[4] -= mi.y;
        oi[5] -= mi.z;
    }
    let oj = &mut force[bj..bj + N];
    oj[0] += f.x;
    oj[1] += f.y;
    oj[2] += f.z;
    if N == 6 {
        let mj = rj.cross(f);
        oj[3] += mj.x;
        oj[4] += mj.y;
        oj[5] += mj.z;
    }
}

#[inline(always)]
fn update_chunk_impl<M: Material + ?Sized, const N: usize, const ENERGY: bool>(
    law: &M,
    c: &Chunk<'_>,
    history: &mut [f64],
    sigma: &mut [[f64; 3]],
    tv: &mut [f64],
    force: &mut [f64],
    energy: &mut f64,
) {
    let h = law.history_len();
    let volumetric = law.uses_volumetric_strain();
    let vstress = law.has_volumetric_stress() && !tv.is_empty();
    let g = &c.facets;
    let nf = g.len();
    let (n, m, area, length, ri, rj, tet, slots) = (
        &g.n[..nf],
        &g.m[..nf],
        &g.area[..nf],
        &g.length[..nf],
        &g.ri[..nf],
        &g.rj[..nf],
        &g.tet[..nf],
        &c.slots[..nf],
    );
    let sigma = &mut sigma[..nf];
    let history = &mut history[..nf * h];
    let u = c.u;
    let mut e = 0.0;
    // The tet volumetric strain a facet's law reads (0 without one).
    let ev_at = |k: usize| {
        if !volumetric || tet[k] == crate::mesh::NO_TET {
            0.0
        } else {
            c.eps_v.get(tet[k] as usize).copied().unwrap_or(0.0)
        }
    };
    if !law.stress_in_blocks() {
        // One facet at a time: strains, the law, the forces.
        for k in 0..nf {
            let [si, sj] = slots[k];
            let (bi, bj) = (si as usize * N, sj as usize * N);
            let (nk, mk) = (n[k], m[k]);
            // l = n × m: the bits of the stored frame (built by `facet_frame`), not re-read.
            let lk = nk.cross(mk);
            let (rik, rjk) = (ri[k], rj[k]);
            let d = jump_at::<N>(u, bi, bj, rik, rjk);
            let eps = strain_of_jump(d, nk, mk, lk, length[k]);
            let ev = ev_at(k);
            let p = FacetPoint {
                strain: eps,
                volumetric_strain: ev,
                length: length[k],
                dt: c.dt,
                // What `sigma[k]` holds before this update: the traction the last one returned.
                previous_stress: sigma[k],
            };
            let st = law.stress(&p, &mut history[k * h..(k + 1) * h]);
            sigma[k] = st;
            if vstress {
                let t_v = law.volumetric_stress(st, &history[k * h..(k + 1) * h]);
                tv[k] = area[k] * length[k] * t_v;
            }
            if ENERGY {
                // As `stored_energy` sums it: ψ at the new state, times A, times ℓ.
                let psi = law.stored_energy_density(eps, st, &history[k * h..(k + 1) * h]);
                e += psi * area[k] * length[k];
            }
            let f = (nk * st[0] + mk * st[1] + lk * st[2]) * area[k];
            add_facet_force::<N>(force, bi, bj, f, rik, rjk);
        }
    } else {
        // In blocks of FACET_BLOCK facets: the strains of the block, the law on the block
        // (`stress_block`, which may order its work across the block's facets), then the forces in
        // facet order. Every facet gets the operations of a facet-at-a-time loop: the same bits.
        let blank = FacetPoint {
            strain: [0.0; 3],
            volumetric_strain: 0.0,
            length: 0.0,
            dt: 0.0,
            previous_stress: [0.0; 3],
        };
        let mut points = [blank; FACET_BLOCK];
        for a in (0..nf).step_by(FACET_BLOCK) {
            let b = (a + FACET_BLOCK).min(nf);
            let points = &mut points[..b - a];
            for (k, p) in (a..b).zip(points.iter_mut()) {
                let [si, sj] = slots[k];
                let (bi, bj) = (si as usize * N, sj as usize * N);
                let (nk, mk) = (n[k], m[k]);
                // l = n × m: the bits of the stored frame (built by `facet_frame`), not re-read.
                let lk = nk.cross(mk);
                let d = jump_at::<N>(u, bi, bj, ri[k], rj[k]);
                let eps = strain_of_jump(d, nk, mk, lk, length[k]);
                let ev = ev_at(k);
                *p = FacetPoint {
                    strain: eps,
                    volumetric_strain: ev,
                    length: length[k],
                    dt: c.dt,
                    // What `sigma[k]` holds before this update: the traction the last one returned.
                    previous_stress: sigma[k],
                };
            }
            law.stress_block(points, &mut history[a * h..b * h], &mut sigma[a..b]);
            for (k, p) in (a..b).zip(points.iter()) {
                let [si, sj] = slots[k];
                let (bi, bj) = (si as usize * N, sj as usize * N);
                let (nk, mk) = (n[k], m[k]);
                let lk = nk.cross(mk);
                let (rik, rjk) = (ri[k], rj[k]);
                let eps = p.strain;
                let st = sigma[k];
                if vstress {
                    let t_v = law.volumetric_stress(st, &history[k * h..(k + 1) * h]);
                    tv[k] = area[k] * length[k] * t_v;
                }
                if ENERGY {
                    // As `stored_energy` sums it: ψ at the new state, times A, times ℓ.
                    let psi = law.stored_energy_density(eps, st, &history[k * h..(k + 1) * h]);
                    e += psi * area[k] * length[k];
                }
                let f = (nk * st[0] + mk * st[1] + lk * st[2]) * area[k];
                add_facet_force::<N>(force, bi, bj, f, rik, rjk);
            }
        }
    }
    if ENERGY {
        *energy = e;
    }
}

/// Set by [`use_baseline_kernel`]: the baseline build of the force kernel even where AVX2 is
/// available.
static BASELINE_KERNEL: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Run the force kernel's baseline build (`true`) or, where the processor has AVX2, its AVX2
/// build (`false`, the default), for the whole process: for the tests that compare the two
/// builds bit for bit.
#[doc(hidden)]
pub fn use_baseline_kernel(baseline: bool) {
    BASELINE_KERNEL.store(baseline, std::sync::atomic::Ordering::Relaxed);
}

/// Whether [`MaterialKernel::update_chunk`] runs its AVX2 build: the processor has AVX and
/// AVX2 (std caches the answer) and [`use_baseline_kernel`] did not ask for the baseline.
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn avx2_kernel() -> bool {
    !BASELINE_KERNEL.load(std::sync::atomic::Ordering::Relaxed)
        && std::arch::is_x86_feature_detected!("avx")
        && std::arch::is_x86_feature_detected!("avx2")
}

/// Whether [`MaterialKernel::update_chunk`] runs an AVX2 build: never off x86-64.
#[cfg(not(target_arch = "x86_64"))]
#[inline]
pub fn avx2_kernel() -> bool {
    false
}

/// [`MaterialKernel::update_chunk`] compiled with AVX and AVX2 enabled (only those; not FMA):
/// the same code with the wider instruction set (three-operand forms, 256-bit moves). Rust
/// never fuses a multiply and an add into one rounding unless asked (`mul_add`), and the AVX
/// forms of the scalar and packed operations round as the SSE2 ones do, so the results are
/// the same bits as the baseline build (`tests/avx2_kernel.rs`, and the history-guard on
/// every scene).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn update_chunk_avx2<M: Material + ?Sized>(
    law: &M,
    c: &Chunk<'_>,
    ndof: usize,
    h: &mut [f64],
    s: &mut [[f64; 3]],
    v: &mut [f64],
    f: &mut [f64],
    energy: Option<&mut f64>,
) {
    update_chunk_for(law, c, ndof, h, s, v, f, energy);
}

/// [`update_chunk_impl`] for the DOFs per particle `ndof` and with or without the energy: the
/// one body of both builds of [`MaterialKernel::update_chunk`] (inlined into each).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn update_chunk_for<M: Material + ?Sized>(
    law: &M,
    c: &Chunk<'_>,
    ndof: usize,
    h: &mut [f64],
    s: &mut [[f64; 3]],
    v: &mut [f64],
    f: &mut [f64],
    energy: Option<&mut f64>,
) {
    match (ndof, energy) {
        (3, None) => update_chunk_impl::<M, 3, false>(law, c, h, s, v, f, &mut 0.0),
        (6, None) => update_chunk_impl::<M, 6, false>(law, c, h, s, v, f, &mut 0.0),
        (3, Some(e)) => update_chunk_impl::<M, 3, true>(law, c, h, s, v, f, e),
        (6, Some(e)) => update_chunk_impl::<M, 6, true>(law, c, h, s, v, f, e),
        _ => unreachable!("ndof is 3 or 6"),
    }
}

/// Facets per block of the force kernel ([`Material::stress_block`]).
pub const FACET_BLOCK: usize = 64;

impl<M: Material> MaterialKernel for M {
    fn update_chunk(
        &self,
        chunk: &Chunk<'_>,
        ndof: usize,
        history: &mut [f64],
        sigma: &mut [[f64; 3]],
        volumetric: &mut [f64],
        force: &mut [f64],
        energy: Option<&mut f64>,
    ) {
        let (h, s, v, f) = (history, sigma, volumetric, force);
        #[cfg(target_arch = "x86_64")]
        if avx2_kernel() {
            // SAFETY: the processor has AVX and AVX2 (checked by `avx2_kernel`).
            unsafe { update_chunk_avx2(self, chunk, ndof, h, s, v, f, energy) };
            return;
        }
        update_chunk_for(self, chunk, ndof, h, s, v, f, energy);
    }

    fn stored_energy(
        &self,
        g: FacetSlice<'_>,
        ndof: usize,
        u: &[f64],
        sigma: &[[f64; 3]],
        history: &[f64],
    ) -> f64 {
        let h = self.history_len();
        let mut e = 0.0;
        for k in 0..g.len() {
            let eps = if ndof == 6 {
                facet_strain::<6>(&g, k, u)
            } else {
                facet_strain::<3>(&g, k, u)
            };
            let psi = self.stored_energy_density(eps, sigma[k], &history[k * h..(k + 1) * h]);
            e += psi * g.area[k] * g.length[k];
        }
        e
    }

    fn fields(
        &self,
        g: FacetSlice<'_>,
        ndof: usize,
        u: &[f64],
        eps_v: &[f64],
        sigma: &[[f64; 3]],
        history: &[f64],
        out: &mut [FacetFields],
    ) {
        let h = self.history_len();
        for k in 0..g.len() {
            let eps = if ndof == 6 {
                facet_strain::<6>(&g, k, u)
            } else {
                facet_strain::<3>(&g, k, u)
            };
            let t = g.tet[k];
            let ev = if t == crate::mesh::NO_TET {
                0.0
            } else {
                eps_v.get(t as usize).copied().unwrap_or(0.0)
            };
            let hist = &history[k * h..(k + 1) * h];
            let p = FacetPoint {
                strain: eps,
                volumetric_strain: ev,
                length: g.length[k],
                dt: 0.0,
                previous_stress: sigma[k],
            };
            out[k] = FacetFields {
                damage: self.damage(hist),
                crack_opening: self.crack_opening(&p, sigma[k], hist),
            };
        }
    }
}
