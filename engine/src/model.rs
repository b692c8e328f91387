//! The compiled model and its computational subdomains.
//!
//! A [`Model`] is a scene made concrete: the mesh with derived facet geometry (normal, frame,
//! length, lever arms), facets sorted by material into contiguous ranges, particle masses,
//! and boundary conditions on particle DOFs. A [`Domain`] is what an integrator advances: a set
//! of facets with the particles they touch (renumbered locally), the lumped mass of each DOF,
//! the material history of its facets only, and the prescribed DOFs and loads it owns. Central
//! difference uses one domain holding everything; Gravouil–Combescure uses two.

use crate::material::{Chunk, FacetFields, MaterialKernel};
use crate::mesh::{DofKind, NO_TET};
use glam::DVec3;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Facet geometry in structure-of-arrays form.
#[derive(Clone, Debug, Default)]
pub struct FacetSet {
    /// First particle (local ids in a [`Domain`], model ids in a [`Model`]).
    pub i: Vec<u32>,
    /// Second particle.
    pub j: Vec<u32>,
    /// Unit normal along the edge i→j.
    pub n: Vec<DVec3>,
    /// First unit tangent.
    pub m: Vec<DVec3>,
    /// Second unit tangent, l = n × m.
    pub l: Vec<DVec3>,
    /// Projected area A [m²].
    pub area: Vec<f64>,
    /// Edge length ℓ [m].
    pub length: Vec<f64>,
    /// Lever arm r_i = x_c − x_i [m].
    pub ri: Vec<DVec3>,
    /// Lever arm r_j = x_c − x_j [m].
    pub rj: Vec<DVec3>,
    /// Centroid x_c [m].
    pub centroid: Vec<DVec3>,
    /// Tet id (local in a domain) or [`NO_TET`].
    pub tet: Vec<u32>,
    /// Index of the facet in the model's facet order.
    pub model_id: Vec<u32>,
}

/// A borrowed view of a contiguous range of a [`FacetSet`].
#[derive(Clone, Copy, Debug)]
pub struct FacetSlice<'a> {
    /// See [`FacetSet::i`].
    pub i: &'a [u32],
    /// See [`FacetSet::j`].
    pub j: &'a [u32],
    /// See [`FacetSet::n`].
    pub n: &'a [DVec3],
    /// See [`FacetSet::m`].
    pub m: &'a [DVec3],
    /// See [`FacetSet::l`].
    pub l: &'a [DVec3],
    /// See [`FacetSet::area`].
    pub area: &'a [f64],
    /// See [`FacetSet::length`].
    pub length: &'a [f64],
    /// See [`FacetSet::ri`].
    pub ri: &'a [DVec3],
    /// See [`FacetSet::rj`].
    pub rj: &'a [DVec3],
    /// See [`FacetSet::tet`].
    pub tet: &'a [u32],
}

impl FacetSlice<'_> {
    /// Number of facets in the view.
    pub fn len(&self) -> usize {
        self.i.len()
    }
    /// True when the view is empty.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }
}

impl FacetSet {
    /// Number of facets.
    pub fn len(&self) -> usize {
        self.i.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }
    /// View of facets `a..b`.
    pub fn slice(&self, a: usize, b: usize) -> FacetSlice<'_> {
        FacetSlice {
            i: &self.i[a..b],
            j: &self.j[a..b],
            n: &self.n[a..b],
            m: &self.m[a..b],
            l: &self.l[a..b],
            area: &self.area[a..b],
            length: &self.length[a..b],
            ri: &self.ri[a..b],
            rj: &self.rj[a..b],
            tet: &self.tet[a..b],
        }
    }
    /// An empty set with room for `n` facets in every array.
    fn with_capacity(n: usize) -> Self {
        FacetSet {
            i: Vec::with_capacity(n),
            j: Vec::with_capacity(n),
            n: Vec::with_capacity(n),
            m: Vec::with_capacity(n),
            l: Vec::with_capacity(n),
            area: Vec::with_capacity(n),
            length: Vec::with_capacity(n),
            ri: Vec::with_capacity(n),
            rj: Vec::with_capacity(n),
            centroid: Vec::with_capacity(n),
            tet: Vec::with_capacity(n),
            model_id: Vec::with_capacity(n),
        }
    }
    /// Heap bytes held by the arrays.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        (self.i.capacity() + self.j.capacity() + self.tet.capacity() + self.model_id.capacity())
            * size_of::<u32>()
            + (self.area.capacity() + self.length.capacity()) * size_of::<f64>()
            + (self.n.capacity()
                + self.m.capacity()
                + self.l.capacity()
                + self.ri.capacity()
                + self.rj.capacity()
                + self.centroid.capacity())
                * size_of::<DVec3>()
    }
    /// Append facet `k` of `other`, with particle and tet ids mapped.
    fn push_from(&mut self, other: &FacetSet, k: usize, i: u32, j: u32, tet: u32) {
        self.i.push(i);
        self.j.push(j);
        self.n.push(other.n[k]);
        self.m.push(other.m[k]);
        self.l.push(other.l[k]);
        self.area.push(other.area[k]);
        self.length.push(other.length[k]);
        self.ri.push(other.ri[k]);
        self.rj.push(other.rj[k]);
        self.centroid.push(other.centroid[k]);
        self.tet.push(tet);
        self.model_id.push(other.model_id[k]);
    }
}

/// A contiguous range of facets sharing one material.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MaterialRange {
    /// Index into the materials list.
    pub material: usize,
    /// First facet.
    pub start: usize,
    /// One past the last facet.
    pub end: usize,
    /// Offset of the range's history in the history array.
    pub history_offset: usize,
}

/// Time history of a prescribed DOF or of a load: a value reached by a linear ramp.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
pub struct Ramp {
    /// Final value (velocity [m/s or rad/s] or force [N]).
    pub value: f64,
    /// Ramp duration [s]; 0 means a step at t = 0.
    pub ramp: f64,
}

impl Ramp {
    /// Value at time t.
    pub fn at(&self, t: f64) -> f64 {
        if self.ramp <= 0.0 || t >= self.ramp {
            self.value
        } else {
            self.value * (t / self.ramp).max(0.0)
        }
    }
    /// Integral of the value from 0 to t.
    pub fn integral(&self, t: f64) -> f64 {
        if t <= 0.0 {
            0.0
        } else if self.ramp <= 0.0 {
            self.value * t
        } else if t < self.ramp {
            self.value * t * t / (2.0 * self.ramp)
        } else {
            self.value * (t - 0.5 * self.ramp)
        }
    }
    /// Time derivative of the value at t.
    pub fn rate(&self, t: f64) -> f64 {
        if self.ramp > 0.0 && t < self.ramp && t >= 0.0 {
            self.value / self.ramp
        } else {
            0.0
        }
    }
}

/// How a prescribed DOF moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Motion {
    /// Held at zero.
    Fixed,
    /// Velocity follows a ramp; displacement is its integral.
    Velocity(Ramp),
}

impl Motion {
    /// (displacement, velocity, acceleration) at time t.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        match self {
            Motion::Fixed => (0.0, 0.0, 0.0),
            Motion::Velocity(r) => (r.integral(t), r.at(t), r.rate(t)),
        }
    }
}

/// A prescribed DOF of a model particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Constraint {
    /// Model particle id.
    pub particle: u32,
    /// DOF 0..6 (x, y, z, θx, θy, θz).
    pub dof: u8,
    /// Motion.
    pub motion: Motion,
}

/// An applied force on one DOF of a model particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Load {
    /// Model particle id.
    pub particle: u32,
    /// DOF 0..6.
    pub dof: u8,
    /// Force [N] (or moment [N·m]) on this particle.
    pub force: Ramp,
}

/// The compiled scene.
pub struct Model {
    /// DOF kind of the mesh.
    pub dofs: DofKind,
    /// Reference positions [m].
    pub x0: Vec<DVec3>,
    /// Particle radii [m].
    pub radius: Vec<f64>,
    /// Particle masses [kg].
    pub mass: Vec<f64>,
    /// Diagonal rotational inertia [kg·m²].
    pub inertia: Vec<DVec3>,
    /// Facets, sorted by material.
    pub facets: FacetSet,
    /// Material ranges over `facets`.
    pub ranges: Vec<MaterialRange>,
    /// Materials (one per scene entry that is used).
    pub materials: Vec<Arc<dyn MaterialKernel>>,
    /// Material names (their plugin names) for reports.
    pub material_names: Vec<String>,
    /// Tets (model particle ids).
    pub tets: Vec<[u32; 4]>,
    /// Reference tet volumes (signed) [m³].
    pub tet_volume: Vec<f64>,
    /// Prescribed DOFs.
    pub constraints: Vec<Constraint>,
    /// Applied loads.
    pub loads: Vec<Load>,
    /// Initial velocities: (model particle, DOF 0..6, value [m/s or rad/s]).
    pub initial_velocity: Vec<(u32, u8, f64)>,
    /// Named particle sets.
    pub sets: BTreeMap<String, Vec<u32>>,
    /// Facet polygon vertices, for output, in model facet order.
    pub facet_vertices: Option<Vec<[DVec3; 3]>>,
}

impl Model {
    /// DOFs per particle (3 or 6).
    pub fn ndof(&self) -> usize {
        self.dofs.per_particle()
    }
    /// Number of particles.
    pub fn n_particles(&self) -> usize {
        self.x0.len()
    }
    /// Whether any material reads the tet volumetric strain.
    pub fn needs_volumetric_strain(&self) -> bool {
        !self.tets.is_empty()
            && self
                .ranges
                .iter()
                .any(|r| self.materials[r.material].uses_volumetric_strain())
    }
    /// Lumped mass of model DOF `d` of particle `p` [kg or kg·m²].
    pub fn dof_mass(&self, p: usize, d: usize) -> f64 {
        if d < 3 {
            self.mass[p]
        } else {
            self.inertia[p][d - 3]
        }
    }
    /// Which material range facet `k` (model order) belongs to.
    pub fn range_of(&self, k: usize) -> usize {
        self.ranges
            .iter()
            .position(|r| k >= r.start && k < r.end)
            .expect("facet in a range")
    }
}

/// Most facets per assembly chunk.
pub const MAX_CHUNK: usize = 4096;
/// Fewest facets per assembly chunk.
pub const MIN_CHUNK: usize = 256;
/// Chunks a domain is cut into at least, while chunks stay above [`MIN_CHUNK`] (load balance
/// of small domains, such as the S part of a multi-time-step run).
const MIN_CHUNKS: usize = 48;
/// Below this many facets, force assembly runs on the calling thread (same chunks, same bits).
pub const PARALLEL_MIN_FACETS: usize = 16 * 1024;

/// Facets per assembly chunk of a domain of `nf` facets: [`MAX_CHUNK`] on the serial path
/// (below [`PARALLEL_MIN_FACETS`]), else a power of two in [`MIN_CHUNK`]..=[`MAX_CHUNK`] giving
/// at least [`MIN_CHUNKS`] chunks where it can. A function of the domain alone — never of the
/// thread count — so the summation order is fixed.
pub fn chunk_len(nf: usize) -> usize {
    if nf < PARALLEL_MIN_FACETS {
        // The serial path: long chunks, fewest slots.
        return MAX_CHUNK;
    }
    (nf / MIN_CHUNKS)
        .next_power_of_two()
        .clamp(MIN_CHUNK, MAX_CHUNK)
}
/// Particles per parallel task of the final per-particle sum.
const PARTICLE_BLOCK: usize = 1024;

/// The chunks of one material range in an [`Assembly`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RangeChunks {
    /// Index of the range's first chunk.
    pub first_chunk: usize,
    /// Number of chunks (⌈facets / chunk⌉).
    pub chunks: usize,
    /// Slot stride of the range's chunks (the most slots any of them uses).
    pub pad: usize,
    /// Slot index of the range's first slot.
    pub slot_base: usize,
}

/// The force-assembly layout of a domain (DESIGN §9).
///
/// Facets are sorted along a space-filling (Morton) curve inside each material range and cut
/// into chunks of [`chunk_len`] facets (at most [`MAX_CHUNK`]). The particles a chunk touches are its *slots*, numbered in
/// the order first seen; each facet stores its two slot numbers. A force evaluation then
/// 1. gathers the slots' DOFs from `u` into a small per-chunk buffer,
/// 2. runs the fused material kernel over the chunk (strain → law → force), accumulating the
///    facet forces into the chunk's slots ([`MaterialKernel::update_chunk`]),
/// 3. sums, for every particle, its slots over the chunks in chunk order.
///
/// Chunks are independent (run in parallel), and every sum has a fixed order (facet order in
/// a chunk, chunk order across chunks), so the result is the same bits for any thread count;
/// no atomics, no per-thread buffers. A facet carries 4 bytes of slot numbers instead of a
/// force record, and a particle appears in only a few chunks, so the final sum is cheap.
#[derive(Clone, Debug, Default)]
pub struct Assembly {
    /// Facets per chunk ([`chunk_len`] of the domain's facet count).
    pub chunk: usize,
    /// Per facet: the slots of its particles i and j in its chunk.
    pub slots: Vec<[u16; 2]>,
    /// Per material range of the domain, in the same order.
    pub ranges: Vec<RangeChunks>,
    /// Per slot (chunks padded to their range's `pad`): the local particle, `u32::MAX` for
    /// padding.
    pub slot_particle: Vec<u32>,
    /// Slots used by each chunk.
    pub chunk_slots: Vec<u32>,
    /// Particle → its slots, ascending (CSR): start of each particle's entries, length n + 1.
    pub part_offsets: Vec<u32>,
    /// Slot indices of each particle, ascending (the fixed summation order).
    pub part_slots: Vec<u32>,
    /// Scratch: the slots' DOFs (`ndof` values per slot).
    slot_u: Vec<f64>,
    /// Scratch: the slots' forces (`ndof` values per slot).
    slot_f: Vec<f64>,
}

impl Assembly {
    /// The layout of `facets` (local particle ids, `np` particles) cut along `ranges`.
    fn build(np: usize, ndof: usize, facets: &FacetSet, ranges: &[MaterialRange]) -> Self {
        let nf = facets.len();
        let chunk = chunk_len(nf);
        let mut slots = vec![[0u16; 2]; nf];
        let mut mark = vec![u32::MAX; np];
        let mut slot_of = vec![0u16; np];
        let mut flat: Vec<u32> = Vec::with_capacity(nf / 4 + 16);
        let mut flat_start = vec![0usize];
        let mut chunk_slots = Vec::new();
        let mut range_chunks = Vec::with_capacity(ranges.len());
        let mut cid = 0u32;
        for r in ranges {
            let first = cid as usize;
            let mut pad = 0;
            let mut a = r.start;
            while a < r.end {
                let b = (a + chunk).min(r.end);
                let base = flat.len();
                for (k, sl) in slots.iter_mut().enumerate().take(b).skip(a) {
                    for (side, p) in [facets.i[k], facets.j[k]].into_iter().enumerate() {
                        let p = p as usize;
                        if mark[p] != cid {
                            mark[p] = cid;
                            slot_of[p] = (flat.len() - base) as u16;
                            flat.push(p as u32);
                        }
                        sl[side] = slot_of[p];
                    }
                }
                let used = flat.len() - base;
                chunk_slots.push(used as u32);
                flat_start.push(flat.len());
                pad = pad.max(used);
                cid += 1;
                a = b;
            }
            range_chunks.push(RangeChunks {
                first_chunk: first,
                chunks: cid as usize - first,
                pad,
                slot_base: 0,
            });
        }
        let mut total = 0;
        for rc in &mut range_chunks {
            rc.slot_base = total;
            total += rc.chunks * rc.pad;
        }
        let mut slot_particle = vec![u32::MAX; total];
        for rc in &range_chunks {
            for c in 0..rc.chunks {
                let cc = rc.first_chunk + c;
                let src = &flat[flat_start[cc]..flat_start[cc + 1]];
                let at = rc.slot_base + c * rc.pad;
                slot_particle[at..at + src.len()].copy_from_slice(src);
            }
        }
        let mut count = vec![0u32; np + 1];
        for &p in slot_particle.iter().filter(|&&p| p != u32::MAX) {
            count[p as usize + 1] += 1;
        }
        for p in 0..np {
            count[p + 1] += count[p];
        }
        let part_offsets = count.clone();
        let mut fill = count;
        let mut part_slots = vec![0u32; part_offsets[np] as usize];
        for (s, &p) in slot_particle.iter().enumerate() {
            if p != u32::MAX {
                part_slots[fill[p as usize] as usize] = s as u32;
                fill[p as usize] += 1;
            }
        }
        Assembly {
            chunk,
            slots,
            ranges: range_chunks,
            slot_particle,
            chunk_slots,
            part_offsets,
            part_slots,
            slot_u: vec![0.0; total * ndof],
            slot_f: vec![0.0; total * ndof],
        }
    }

    /// Number of chunks.
    pub fn n_chunks(&self) -> usize {
        self.chunk_slots.len()
    }

    /// Slots in use (a particle counts once per chunk it is touched by).
    pub fn n_slots(&self) -> usize {
        self.part_slots.len()
    }

    /// Heap bytes held.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        self.slots.capacity() * size_of::<[u16; 2]>()
            + self.ranges.capacity() * size_of::<RangeChunks>()
            + (self.slot_particle.capacity()
                + self.chunk_slots.capacity()
                + self.part_offsets.capacity()
                + self.part_slots.capacity())
                * size_of::<u32>()
            + (self.slot_u.capacity() + self.slot_f.capacity()) * size_of::<f64>()
    }
}

/// Copy the DOFs (`N` per particle) of the slots' particles `sp` from `u` into `su`, and zero
/// the slots' forces `sf`.
#[inline]
fn gather_slots<const N: usize>(su: &mut [f64], sf: &mut [f64], sp: &[u32], u: &[f64]) {
    for ((d, f), &p) in su.chunks_exact_mut(N).zip(sf.chunks_exact_mut(N)).zip(sp) {
        let o = p as usize * N;
        let s = &u[o..o + N];
        for k in 0..N {
            d[k] = s[k];
            f[k] = 0.0;
        }
    }
}

/// `block` (particles `p0..`, `N` values each) = the sum of each particle's slots of `sf`, in
/// the order of `entries` (ascending slot index: chunk order).
#[inline]
fn sum_slots<const N: usize>(
    p0: usize,
    block: &mut [f64],
    offsets: &[u32],
    entries: &[u32],
    sf: &[f64],
) {
    for (q, out) in block.chunks_exact_mut(N).enumerate() {
        let p = p0 + q;
        let mut acc = [0.0; N];
        for &s in &entries[offsets[p] as usize..offsets[p + 1] as usize] {
            let v = &sf[s as usize * N..s as usize * N + N];
            for k in 0..N {
                acc[k] += v[k];
            }
        }
        out.copy_from_slice(&acc);
    }
}

/// Morton (Z-order) key of `p` in the cube of edge 1/`scale` at `lo`, 21 bits per axis.
fn morton_key(p: DVec3, lo: DVec3, scale: f64) -> u64 {
    fn spread(v: f64) -> u64 {
        let mut x = (v.clamp(0.0, 1.0) * 2_097_151.0) as u64;
        x &= 0x1f_ffff;
        x = (x | x << 32) & 0x001f_0000_0000_ffff;
        x = (x | x << 16) & 0x001f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        x = (x | x << 2) & 0x1249_2492_4924_9249;
        x
    }
    let q = (p - lo) * scale;
    spread(q.x) | spread(q.y) << 1 | spread(q.z) << 2
}

/// A prescribed DOF of a domain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrescribedDof {
    /// Flat DOF index in the domain's vectors.
    pub dof: usize,
    /// Motion.
    pub motion: Motion,
}

/// A loaded DOF of a domain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadedDof {
    /// Flat DOF index.
    pub dof: usize,
    /// Force history [N].
    pub force: Ramp,
}

/// Counters of [`Domain::internal_forces`] (for `ldpm bench`: where the time of a step goes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceStats {
    /// Evaluations.
    pub evaluations: u64,
    /// Wall time spent in them [s].
    pub seconds: f64,
}

/// One computational subdomain.
pub struct Domain {
    /// DOFs per particle.
    pub ndof: usize,
    /// Local particle → model particle.
    pub global: Vec<u32>,
    /// Reference positions of the local particles [m].
    pub x0: Vec<DVec3>,
    /// Lumped mass of every DOF [kg, kg·m²] (length ndof × particles).
    pub mass: Vec<f64>,
    /// 1 / `mass` of every DOF, for the integrators' per-DOF loops.
    pub inv_mass: Vec<f64>,
    /// Facets with local particle ids, sorted by material.
    pub facets: FacetSet,
    /// Material ranges over `facets`.
    pub ranges: Vec<MaterialRange>,
    /// Materials, shared with the model.
    pub materials: Vec<Arc<dyn MaterialKernel>>,
    /// Material history of the facets that need it (others carry none).
    pub history: Vec<f64>,
    /// Tets with local ids (only when a material reads ε_V).
    pub tets: Vec<[u32; 4]>,
    /// Reference volumes of `tets` [m³].
    pub tet_volume: Vec<f64>,
    /// Volumetric strain per tet.
    pub eps_v: Vec<f64>,
    /// The chunked force-assembly layout and its scratch buffers.
    pub assembly: Assembly,
    /// Internal-force evaluations so far and their wall time.
    pub force_stats: ForceStats,
    /// Per-chunk partial sums of [`Domain::stored_energy`].
    energy_scratch: std::sync::Mutex<Vec<f64>>,
    /// Facet tractions [σ_N, σ_M, σ_L] [Pa] at the last force evaluation.
    pub sigma: Vec<[f64; 3]>,
    /// Prescribed DOFs, in ascending DOF order, each DOF once.
    pub prescribed: Vec<PrescribedDof>,
    /// Loaded DOFs, in ascending DOF order (a DOF may carry several loads).
    pub loads: Vec<LoadedDof>,
    /// Initial velocities: (flat DOF, value).
    pub initial_velocity: Vec<(usize, f64)>,
}

impl Domain {
    /// The domain of the whole model (central difference).
    pub fn whole(model: &Model) -> Domain {
        let all: Vec<u32> = (0..model.facets.len() as u32).collect();
        Domain::subset(model, &all, &[], &|_| 1.0)
    }

    /// A domain of the model facets `facet_ids` (model order, any order given), the particles
    /// they touch plus `extra_particles` (model ids of particles with no facet here), with each
    /// particle's mass, inertia and loads scaled by `share(model particle)`. Every constraint of
    /// a particle in the domain is kept.
    pub fn subset(
        model: &Model,
        facet_ids: &[u32],
        extra_particles: &[u32],
        share: &dyn Fn(u32) -> f64,
    ) -> Domain {
        let ndof = model.ndof();
        let np = model.n_particles();
        let mut ids = facet_ids.to_vec();
        ids.sort_unstable();
        ids.dedup();
        // Local particle numbering: in order of model id.
        let mut used = vec![false; np];
        for &k in &ids {
            used[model.facets.i[k as usize] as usize] = true;
            used[model.facets.j[k as usize] as usize] = true;
        }
        for &p in extra_particles {
            used[p as usize] = true;
        }
        let mut local = vec![u32::MAX; np];
        let mut global = Vec::new();
        for p in 0..np {
            if used[p] {
                local[p] = global.len() as u32;
                global.push(p as u32);
            }
        }
        let needs_ev = model.needs_volumetric_strain();
        let mut tet_local = vec![u32::MAX; if needs_ev { model.tets.len() } else { 0 }];
        let mut tets = Vec::new();
        let mut tet_volume = Vec::new();
        let mut facets = FacetSet::with_capacity(ids.len());
        let mut ranges = Vec::new();
        let mut history_len = 0;
        // Facets in Morton order of their centroids inside each range (ties: model order), so
        // a chunk of consecutive facets is a compact region touching few particles.
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for &k in &ids {
            let c = model.facets.centroid[k as usize];
            lo = lo.min(c);
            hi = hi.max(c);
        }
        let extent = (hi - lo).max_element();
        let scale = if extent > 0.0 && extent.is_finite() {
            1.0 / extent
        } else {
            0.0
        };
        let mut order: Vec<(u64, u32)> = Vec::new();
        for r in &model.ranges {
            let start = facets.len();
            order.clear();
            order.extend(
                ids.iter()
                    .filter(|&&k| (k as usize) >= r.start && (k as usize) < r.end)
                    .map(|&k| (morton_key(model.facets.centroid[k as usize], lo, scale), k)),
            );
            order.sort_unstable();
            for &(_, k) in &order {
                let k = k as usize;
                let mut t = NO_TET;
                if needs_ev && model.facets.tet[k] != NO_TET {
                    let mt = model.facets.tet[k] as usize;
                    if tet_local[mt] == u32::MAX {
                        let nodes = model.tets[mt];
                        if nodes.iter().all(|&v| used[v as usize]) {
                            tet_local[mt] = tets.len() as u32;
                            tets.push(nodes.map(|v| local[v as usize]));
                            tet_volume.push(model.tet_volume[mt]);
                        }
                    }
                    t = tet_local[mt];
                    if t == u32::MAX {
                        t = NO_TET;
                    }
                }
                let (i, j) = (model.facets.i[k], model.facets.j[k]);
                facets.push_from(&model.facets, k, local[i as usize], local[j as usize], t);
            }
            let end = facets.len();
            if end > start {
                let h = model.materials[r.material].history_len();
                ranges.push(MaterialRange {
                    material: r.material,
                    start,
                    end,
                    history_offset: history_len,
                });
                history_len += h * (end - start);
            }
        }
        let mut history = vec![0.0; history_len];
        for r in &ranges {
            let mat = &model.materials[r.material];
            let h = mat.history_len();
            for k in r.start..r.end {
                let o = r.history_offset + (k - r.start) * h;
                mat.init_history(facets.length[k], &mut history[o..o + h]);
            }
        }
        let mut mass = vec![0.0; ndof * global.len()];
        for (lp, &gp) in global.iter().enumerate() {
            let s = share(gp);
            for d in 0..ndof {
                mass[lp * ndof + d] = s * model.dof_mass(gp as usize, d);
            }
        }
        let mut prescribed: Vec<PrescribedDof> = model
            .constraints
            .iter()
            .filter(|c| local[c.particle as usize] != u32::MAX)
            .map(|c| PrescribedDof {
                dof: local[c.particle as usize] as usize * ndof + c.dof as usize,
                motion: c.motion,
            })
            .collect();
        // Ascending DOF order (the integrators' per-DOF loops walk them chunk by chunk); a DOF
        // constrained twice keeps its last constraint.
        prescribed.reverse();
        prescribed.sort_by_key(|p| p.dof);
        prescribed.dedup_by_key(|p| p.dof);
        let inv_mass = mass.iter().map(|&m| 1.0 / m).collect();
        let mut loads: Vec<LoadedDof> = model
            .loads
            .iter()
            .filter(|l| local[l.particle as usize] != u32::MAX)
            .map(|l| {
                let s = share(l.particle);
                LoadedDof {
                    dof: local[l.particle as usize] as usize * ndof + l.dof as usize,
                    force: Ramp {
                        value: l.force.value * s,
                        ramp: l.force.ramp,
                    },
                }
            })
            .collect();
        // Ascending DOF order (stable: the loads of one DOF keep their order, so their sum).
        loads.sort_by_key(|l| l.dof);
        let initial_velocity = model
            .initial_velocity
            .iter()
            .filter(|iv| local[iv.0 as usize] != u32::MAX)
            .map(|&(p, d, v)| (local[p as usize] as usize * ndof + d as usize, v))
            .collect();
        let assembly = Assembly::build(global.len(), ndof, &facets, &ranges);
        let n_chunks = assembly.n_chunks();
        let nf = facets.len();
        let x0 = global.iter().map(|&p| model.x0[p as usize]).collect();
        let ntets = tets.len();
        Domain {
            ndof,
            global,
            x0,
            mass,
            inv_mass,
            facets,
            ranges,
            materials: model.materials.clone(),
            history,
            tets,
            tet_volume,
            eps_v: vec![0.0; ntets],
            assembly,
            force_stats: ForceStats::default(),
            energy_scratch: std::sync::Mutex::new(vec![0.0; n_chunks]),
            sigma: vec![[0.0; 3]; nf],
            prescribed,
            loads,
            initial_velocity,
        }
    }

    /// Set the initial velocities of this domain in `v` (prescribed DOFs are set afterwards
    /// by their motion).
    pub fn apply_initial_velocity(&self, v: &mut [f64]) {
        for &(d, val) in &self.initial_velocity {
            v[d] = val;
        }
    }

    /// Number of local particles.
    pub fn n_particles(&self) -> usize {
        self.global.len()
    }
    /// Number of DOFs.
    pub fn n_dofs(&self) -> usize {
        self.mass.len()
    }

    /// Internal forces f_int(u) [N, N·m] into `f_int`; updates material history and `sigma`.
    /// Deterministic: the same bits for any number of threads (see [`Assembly`]). Allocates
    /// nothing.
    pub fn internal_forces(&mut self, u: &[f64], dt: f64, f_int: &mut [f64]) {
        assert_eq!(u.len(), self.n_dofs());
        assert_eq!(f_int.len(), self.n_dofs());
        let t0 = std::time::Instant::now();
        let parallel = self.facets.len() >= PARALLEL_MIN_FACETS;
        if parallel && rayon::current_thread_index().is_none() {
            // Called from outside the pool: hand the whole evaluation to one worker, so the
            // parallel loops inside run on the workers' own queues (one cross-thread job per
            // evaluation instead of one per loop).
            rayon::scope(|_| self.assemble(u, dt, f_int, true));
        } else {
            self.assemble(u, dt, f_int, parallel);
        }
        self.force_stats.evaluations += 1;
        self.force_stats.seconds += t0.elapsed().as_secs_f64();
    }

    /// The body of [`Domain::internal_forces`]: `parallel` selects rayon loops over the
    /// chunks (the chunks, and so the bits, are the same either way).
    fn assemble(&mut self, u: &[f64], dt: f64, f_int: &mut [f64], parallel: bool) {
        let ndof = self.ndof;
        if !self.tets.is_empty() {
            let f = if parallel {
                crate::kinematics::volumetric_strains_par
            } else {
                crate::kinematics::volumetric_strains
            };
            f(
                ndof,
                &self.x0,
                &self.tets,
                &self.tet_volume,
                u,
                &mut self.eps_v,
            );
        }
        let Assembly {
            chunk,
            slots,
            ranges: range_chunks,
            slot_particle,
            chunk_slots,
            part_offsets,
            part_slots,
            slot_u,
            slot_f,
        } = &mut self.assembly;
        let (chunk, slots, slot_particle, chunk_slots) =
            (*chunk, &*slots, &*slot_particle, &*chunk_slots);
        let facets = &self.facets;
        let eps_v = &self.eps_v[..];
        for (r, rc) in self.ranges.iter().zip(range_chunks.iter()) {
            let mat = &*self.materials[r.material];
            let h = mat.history_len();
            let sigma = &mut self.sigma[r.start..r.end];
            let hist =
                &mut self.history[r.history_offset..r.history_offset + h * (r.end - r.start)];
            let stride = rc.pad * ndof;
            let span = rc.slot_base * ndof..(rc.slot_base + rc.chunks * rc.pad) * ndof;
            let su = &mut slot_u[span.clone()];
            let sf = &mut slot_f[span];
            let run =
                |c: usize, s: &mut [[f64; 3]], hh: &mut [f64], su: &mut [f64], sf: &mut [f64]| {
                    let a = r.start + c * chunk;
                    let b = a + s.len();
                    let used = chunk_slots[rc.first_chunk + c] as usize;
                    let at = rc.slot_base + c * rc.pad;
                    let su = &mut su[..used * ndof];
                    let sf = &mut sf[..used * ndof];
                    let sp = &slot_particle[at..at + used];
                    if ndof == 6 {
                        gather_slots::<6>(su, sf, sp, u);
                    } else {
                        gather_slots::<3>(su, sf, sp, u);
                    }
                    let work = Chunk {
                        facets: facets.slice(a, b),
                        slots: &slots[a..b],
                        u: su,
                        eps_v,
                        dt,
                    };
                    mat.update_chunk(&work, ndof, hh, s, sf);
                };
            match (parallel, h) {
                (false, 0) => sigma
                    .chunks_mut(chunk)
                    .zip(su.chunks_mut(stride).zip(sf.chunks_mut(stride)))
                    .enumerate()
                    .for_each(|(c, (s, (su, sf)))| run(c, s, &mut [], su, sf)),
                (false, _) => sigma
                    .chunks_mut(chunk)
                    .zip(hist.chunks_mut(chunk * h))
                    .zip(su.chunks_mut(stride).zip(sf.chunks_mut(stride)))
                    .enumerate()
                    .for_each(|(c, ((s, hh), (su, sf)))| run(c, s, hh, su, sf)),
                (true, 0) => sigma
                    .par_chunks_mut(chunk)
                    .zip(su.par_chunks_mut(stride).zip(sf.par_chunks_mut(stride)))
                    .enumerate()
                    .for_each(|(c, (s, (su, sf)))| run(c, s, &mut [], su, sf)),
                (true, _) => sigma
                    .par_chunks_mut(chunk)
                    .zip(hist.par_chunks_mut(chunk * h))
                    .zip(su.par_chunks_mut(stride).zip(sf.par_chunks_mut(stride)))
                    .enumerate()
                    .for_each(|(c, ((s, hh), (su, sf)))| run(c, s, hh, su, sf)),
            }
        }
        // Every particle: the sum of its slots in chunk order.
        let (offsets, entries, sf) = (&*part_offsets, &*part_slots, &*slot_f);
        let sum = |p0: usize, block: &mut [f64]| {
            if ndof == 6 {
                sum_slots::<6>(p0, block, offsets, entries, sf);
            } else {
                sum_slots::<3>(p0, block, offsets, entries, sf);
            }
        };
        if parallel {
            f_int
                .par_chunks_mut(ndof * PARTICLE_BLOCK)
                .enumerate()
                .for_each(|(c, block)| sum(c * PARTICLE_BLOCK, block));
        } else {
            sum(0, f_int);
        }
    }

    /// External forces at time t [N] into `f_ext` (zero where nothing is applied).
    pub fn external_forces(&self, t: f64, f_ext: &mut [f64]) {
        f_ext.fill(0.0);
        for l in &self.loads {
            f_ext[l.dof] += l.force.at(t);
        }
    }

    /// Stored (recoverable) energy Σ A ℓ ψ [J] at displacement `u`, with the tractions of the
    /// last force evaluation. Summed per assembly chunk (in parallel on large domains), then
    /// over the chunks in order: the same bits for any thread count. Allocates nothing.
    pub fn stored_energy(&self, u: &[f64]) -> f64 {
        let mut partial = self
            .energy_scratch
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        let chunk = self.assembly.chunk;
        let parallel = self.facets.len() >= PARALLEL_MIN_FACETS;
        for (r, rc) in self.ranges.iter().zip(&self.assembly.ranges) {
            let mat = &*self.materials[r.material];
            let h = mat.history_len();
            let one = |c: usize, e: &mut f64| {
                let a = r.start + c * chunk;
                let b = (a + chunk).min(r.end);
                let ha = r.history_offset + h * (a - r.start);
                *e = mat.stored_energy(
                    self.facets.slice(a, b),
                    self.ndof,
                    u,
                    &self.sigma[a..b],
                    &self.history[ha..ha + h * (b - a)],
                );
            };
            let mine = &mut partial[rc.first_chunk..rc.first_chunk + rc.chunks];
            if parallel {
                mine.par_iter_mut().enumerate().for_each(|(c, e)| one(c, e));
            } else {
                mine.iter_mut().enumerate().for_each(|(c, e)| one(c, e));
            }
        }
        partial.iter().sum()
    }

    /// Damage and crack opening of every facet (domain order) at displacement `u`.
    pub fn facet_fields(&self, u: &[f64]) -> Vec<FacetFields> {
        let mut out = vec![FacetFields::default(); self.facets.len()];
        let chunk = self.assembly.chunk;
        for r in &self.ranges {
            let mat = &self.materials[r.material];
            let h = mat.history_len();
            out[r.start..r.end]
                .par_chunks_mut(chunk)
                .enumerate()
                .for_each(|(c, o)| {
                    let a = r.start + c * chunk;
                    let b = a + o.len();
                    let ha = r.history_offset + h * (a - r.start);
                    mat.fields(
                        self.facets.slice(a, b),
                        self.ndof,
                        u,
                        &self.eps_v,
                        &self.sigma[a..b],
                        &self.history[ha..ha + h * (b - a)],
                        o,
                    );
                });
        }
        out
    }

    /// Heap bytes held by this domain, (attributed to facets, attributed to particles), for
    /// `ldpm check`. Facets: geometry, tractions, history, assembly layout and scratch, tets
    /// (a tet belongs to its 12 facets). Particles: ids, positions, masses and inverse masses,
    /// the particle → slot index, and the boundary lists. The integrator's state vectors are
    /// not included.
    pub fn bytes(&self) -> (usize, usize) {
        use std::mem::size_of;
        let facet_bytes = self.facets.bytes()
            + self.sigma.capacity() * size_of::<[f64; 3]>()
            + self.history.capacity() * size_of::<f64>()
            + self.assembly.bytes()
            - self.assembly.part_offsets.capacity() * size_of::<u32>()
            + self.tets.capacity() * size_of::<[u32; 4]>()
            + (self.tet_volume.capacity() + self.eps_v.capacity()) * size_of::<f64>()
            + self.ranges.capacity() * size_of::<MaterialRange>()
            + self.assembly.n_chunks() * size_of::<f64>()
            + self.materials.capacity() * size_of::<Arc<dyn MaterialKernel>>();
        let particle_bytes = self.global.capacity() * size_of::<u32>()
            + self.x0.capacity() * size_of::<DVec3>()
            + (self.mass.capacity() + self.inv_mass.capacity()) * size_of::<f64>()
            + self.assembly.part_offsets.capacity() * size_of::<u32>()
            + self.prescribed.capacity() * size_of::<PrescribedDof>()
            + self.loads.capacity() * size_of::<LoadedDof>()
            + self.initial_velocity.capacity() * size_of::<(usize, f64)>();
        (facet_bytes, particle_bytes)
    }
}
