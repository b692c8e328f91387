//! The force-assembly layout of a domain: facets in Morton order inside each material range,
//! cut into chunks, with per-chunk particle *slots* ([`Assembly`]).

use super::facets::{FacetSet, MaterialRange};
use crate::material::{Chunk, MaterialKernel};
use crate::morton::{morton_key, MORTON_MAX};
use glam::DVec3;
use rayon::prelude::*;

/// Most facets per assembly chunk.
pub(crate) const MAX_CHUNK: usize = 4096;
/// Fewest facets per assembly chunk.
pub(crate) const MIN_CHUNK: usize = 256;
/// Chunks a domain is cut into at least, while chunks stay above [`MIN_CHUNK`] (load balance
/// of small domains, such as the S part of a multi-time-step run).
const MIN_CHUNKS: usize = 48;
/// Below this many facets, force assembly runs on the calling thread (same chunks, same bits).
/// Low enough that the small fine levels of a multi-time-step run (a few thousand facets,
/// evaluated at every fine step) use every worker: at 2048 facets a domain has 8 chunks of
/// 256, about 100 µs of work per evaluation on one core against a few µs to fork and join.
pub const PARALLEL_MIN_FACETS: usize = 2048;

/// Facets per assembly chunk of a domain of `nf` facets: [`MAX_CHUNK`] on the serial path
/// (below [`PARALLEL_MIN_FACETS`]), else a power of two in [`MIN_CHUNK`]..=[`MAX_CHUNK`] giving
/// at least [`MIN_CHUNKS`] chunks where it can. A function of the domain alone — never of the
/// thread count — so the summation order is fixed.
pub(crate) fn chunk_len(nf: usize) -> usize {
    if nf < PARALLEL_MIN_FACETS {
        // The serial path: long chunks, fewest slots.
        return MAX_CHUNK;
    }
    (nf / MIN_CHUNKS)
        .next_power_of_two()
        .clamp(MIN_CHUNK, MAX_CHUNK)
}
/// Particles per parallel task of the final per-particle sum: small enough that the
/// dog-bone's fine level (about 1 300 particles) is shared by two threads. Each particle's sum
/// runs over its own slots in a fixed order: the same bits for any task size.
const PARTICLE_BLOCK: usize = 256;

/// The chunks of one material range in an [`Assembly`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RangeChunks {
    /// Index of the range's first chunk.
    pub(crate) first_chunk: usize,
    /// Number of chunks (⌈facets / chunk⌉).
    pub(crate) chunks: usize,
    /// Slot stride of the range's chunks (the most slots any of them uses).
    pub(crate) pad: usize,
    /// Slot index of the range's first slot.
    pub(crate) slot_base: usize,
}

/// The force-assembly layout of a domain (DESIGN §9).
///
/// Facets are sorted along a space-filling (Morton) curve inside each material range and cut
/// into chunks of a fixed number of facets (a power of two up to 4096, a function of the
/// domain's facet count alone). The particles a chunk touches are its *slots*, numbered in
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
    pub(crate) chunk: usize,
    /// Per facet: the slots of its particles i and j in its chunk.
    pub(crate) slots: Vec<[u16; 2]>,
    /// Per material range of the domain, in the same order.
    pub(crate) ranges: Vec<RangeChunks>,
    /// Per slot (chunks padded to their range's `pad`): the local particle, `u32::MAX` for
    /// padding.
    pub(crate) slot_particle: Vec<u32>,
    /// Slots used by each chunk.
    pub(crate) chunk_slots: Vec<u32>,
    /// Particle → its slots, ascending (CSR): start of each particle's entries, length n + 1.
    pub(crate) part_offsets: Vec<u32>,
    /// Slot indices of each particle, ascending (the fixed summation order).
    pub(crate) part_slots: Vec<u32>,
    /// Scratch: the slots' DOFs (`ndof` values per slot).
    slot_u: Vec<f64>,
    /// Scratch: the slots' forces (`ndof` values per slot).
    slot_f: Vec<f64>,
}

impl Assembly {
    /// The layout of `facets` (local particle ids, `np` particles) cut along `ranges`.
    pub(crate) fn build(
        np: usize,
        ndof: usize,
        facets: &FacetSet,
        ranges: &[MaterialRange],
    ) -> Self {
        let chunk = chunk_len(facets.len());
        let cut = ChunkCut::new(np, chunk, facets, ranges);
        let slot_particle = cut.padded_slot_particles();
        let (part_offsets, part_slots) = particle_slots(np, &slot_particle);
        let total = slot_particle.len();
        Assembly {
            chunk,
            slots: cut.slots,
            ranges: cut.ranges,
            slot_particle,
            chunk_slots: cut.chunk_slots,
            part_offsets,
            part_slots,
            slot_u: vec![0.0; total * ndof],
            slot_f: vec![0.0; total * ndof],
        }
    }

    /// The layout of the chunks and slots without the per-facet slot numbers and the scratch
    /// buffers: what [`crate::dist::ForcePlan::new`] reads, for a distributed run's exchange
    /// that rebuilds its plan when rebalancing changes the chunk owners.
    pub fn layout_only(&self) -> Assembly {
        Assembly {
            chunk: self.chunk,
            slots: Vec::new(),
            ranges: self.ranges.clone(),
            slot_particle: self.slot_particle.clone(),
            chunk_slots: self.chunk_slots.clone(),
            part_offsets: self.part_offsets.clone(),
            part_slots: self.part_slots.clone(),
            slot_u: Vec::new(),
            slot_f: Vec::new(),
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
    pub(crate) fn bytes(&self) -> usize {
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

/// The ranges cut into chunks of `chunk` facets, with the slots of every chunk.
struct ChunkCut {
    /// Per facet: the slots of its particles i and j in its chunk.
    slots: Vec<[u16; 2]>,
    /// The particles of every chunk in slot order, chunk after chunk.
    flat: Vec<u32>,
    /// Start of each chunk's particles in `flat` (chunks + 1 entries).
    flat_start: Vec<usize>,
    /// Slots used by each chunk.
    chunk_slots: Vec<u32>,
    /// Per range: its chunks, their slot stride and first slot.
    ranges: Vec<RangeChunks>,
}

impl ChunkCut {
    /// Cut every range of `facets` (local particle ids, `np` particles) into chunks and
    /// number each chunk's particles as slots in the order first seen; then give every range
    /// its slot stride (the most slots a chunk of it uses) and its first slot.
    fn new(np: usize, chunk: usize, facets: &FacetSet, ranges: &[MaterialRange]) -> Self {
        let nf = facets.len();
        let mut cut = ChunkCut {
            slots: vec![[0u16; 2]; nf],
            flat: Vec::with_capacity(nf / 4 + 16),
            flat_start: vec![0usize],
            chunk_slots: Vec::new(),
            ranges: Vec::with_capacity(ranges.len()),
        };
        // `mark[p]` is the last chunk that gave particle p a slot, `slot_of[p]` that slot.
        let mut mark = vec![u32::MAX; np];
        let mut slot_of = vec![0u16; np];
        let mut cid = 0u32;
        for r in ranges {
            let first = cid as usize;
            let mut pad = 0;
            let mut a = r.start;
            while a < r.end {
                let b = (a + chunk).min(r.end);
                let base = cut.flat.len();
                for (k, sl) in cut.slots.iter_mut().enumerate().take(b).skip(a) {
                    for (side, p) in [facets.i[k], facets.j[k]].into_iter().enumerate() {
                        let p = p as usize;
                        if mark[p] != cid {
                            mark[p] = cid;
                            slot_of[p] = (cut.flat.len() - base) as u16;
                            cut.flat.push(p as u32);
                        }
                        sl[side] = slot_of[p];
                    }
                }
                let used = cut.flat.len() - base;
                cut.chunk_slots.push(used as u32);
                cut.flat_start.push(cut.flat.len());
                pad = pad.max(used);
                cid += 1;
                a = b;
            }
            cut.ranges.push(RangeChunks {
                first_chunk: first,
                chunks: cid as usize - first,
                pad,
                slot_base: 0,
            });
        }
        let mut total = 0;
        for rc in &mut cut.ranges {
            rc.slot_base = total;
            total += rc.chunks * rc.pad;
        }
        cut
    }

    /// The local particle of every slot, chunks padded to their range's stride with
    /// `u32::MAX`.
    fn padded_slot_particles(&self) -> Vec<u32> {
        let total = self
            .ranges
            .last()
            .map_or(0, |rc| rc.slot_base + rc.chunks * rc.pad);
        let mut slot_particle = vec![u32::MAX; total];
        for rc in &self.ranges {
            for c in 0..rc.chunks {
                let cc = rc.first_chunk + c;
                let src = &self.flat[self.flat_start[cc]..self.flat_start[cc + 1]];
                let at = rc.slot_base + c * rc.pad;
                slot_particle[at..at + src.len()].copy_from_slice(src);
            }
        }
        slot_particle
    }
}

/// Particle → slots in CSR form: (offsets, length `np` + 1; the slots of each particle,
/// ascending, which is the fixed summation order).
fn particle_slots(np: usize, slot_particle: &[u32]) -> (Vec<u32>, Vec<u32>) {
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
    (part_offsets, part_slots)
}

/// What every chunk of one force evaluation reads.
pub(crate) struct ForceInput<'a> {
    /// The domain's facets.
    pub(crate) facets: &'a FacetSet,
    /// Displacements of the domain's DOFs.
    pub(crate) u: &'a [f64],
    /// Volumetric strain per tet.
    pub(crate) eps_v: &'a [f64],
    /// Time step of the update [s].
    pub(crate) dt: f64,
    /// DOFs per particle.
    pub(crate) ndof: usize,
    /// Rayon loops over the chunks (else a serial loop; the same bits).
    pub(crate) parallel: bool,
    /// A distributed run: only the chunks this rank owns are evaluated (the others' slot
    /// forces and energy partials come from their owners, [`crate::dist::ChunkExchange`]).
    pub(crate) owner: Option<&'a dyn crate::dist::ChunkExchange>,
}

/// Marks a chunk whose facets a domain does not store (a rank of a distributed run keeps
/// only its own: [`crate::model::Domain::keep_own_chunks`]).
pub(crate) const NOT_STORED: usize = usize::MAX;

/// Chunks `c0..c1` of one material range in [`Assembly::range_forces`] with their slices of
/// the outputs and scratch: the stored chunks' tractions and history (consecutive), every
/// chunk's A ℓ t_V (when used), slot buffers and energy partial.
struct ChunkSpan<'a> {
    c0: usize,
    c1: usize,
    sigma: &'a mut [[f64; 3]],
    history: &'a mut [f64],
    volumetric: &'a mut [f64],
    slot_u: &'a mut [f64],
    slot_f: &'a mut [f64],
    energy: &'a mut [f64],
}

/// What [`ChunkSpan::split`] needs of the range: facets per chunk, the range's facets, the
/// chunks' stored positions and the stored range's end, history values per facet, slot
/// values per chunk, whether A ℓ t_V is written.
struct RangeLayout<'a> {
    chunk: usize,
    facets: usize,
    at: &'a [usize],
    end: usize,
    h: usize,
    stride: usize,
    volumetric: bool,
}

impl RangeLayout<'_> {
    /// The stored position of the first stored chunk from `k` on (the stored range's end if
    /// none).
    fn stored_from(&self, k: usize) -> usize {
        self.at[k..]
            .iter()
            .copied()
            .find(|&a| a != NOT_STORED)
            .unwrap_or(self.end)
    }
}

impl<'a> ChunkSpan<'a> {
    /// Chunks `c0..mid` and `mid..c1`.
    fn split(self, mid: usize, l: &RangeLayout<'_>) -> (ChunkSpan<'a>, ChunkSpan<'a>) {
        let stored = l.stored_from(mid) - l.stored_from(self.c0);
        let (s0, s1) = self.sigma.split_at_mut(stored);
        let (h0, h1) = self.history.split_at_mut(stored * l.h);
        let tv = if l.volumetric {
            (mid - self.c0) * l.chunk
        } else {
            0
        };
        let (v0, v1) = self.volumetric.split_at_mut(tv);
        let (u0, u1) = self.slot_u.split_at_mut((mid - self.c0) * l.stride);
        let (f0, f1) = self.slot_f.split_at_mut((mid - self.c0) * l.stride);
        let (e0, e1) = self.energy.split_at_mut(mid - self.c0);
        (
            ChunkSpan {
                c0: self.c0,
                c1: mid,
                sigma: s0,
                history: h0,
                volumetric: v0,
                slot_u: u0,
                slot_f: f0,
                energy: e0,
            },
            ChunkSpan {
                c0: mid,
                c1: self.c1,
                sigma: s1,
                history: h1,
                volumetric: v1,
                slot_u: u1,
                slot_f: f1,
                energy: e1,
            },
        )
    }
}

impl Assembly {
    /// Steps 1 and 2 of a force evaluation for the domain's material range `index` (`range`,
    /// law `mat`, in domain facet numbers): every chunk this process evaluates gathers its
    /// slots' DOFs and runs the fused kernel, which writes the chunk's `sigma` and `history`,
    /// A ℓ t_V into `volumetric` (one per facet of the range, domain order, for a law with a
    /// volumetric stress; else empty) and the chunk's slot forces. Allocates nothing.
    ///
    /// `at` holds, per chunk of the range, the position of its first facet in the stored
    /// arrays (`input.facets`, the slot numbers; [`NOT_STORED`] for a chunk not stored here,
    /// which this process must not evaluate); `sigma` and `history` are the range's stored
    /// facets' values, the stored chunks one after the other in chunk order (on one process:
    /// the whole range), starting at stored position `first`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn range_forces(
        &mut self,
        index: usize,
        range: &MaterialRange,
        at: &[usize],
        first: usize,
        mat: &dyn MaterialKernel,
        input: &ForceInput<'_>,
        sigma: &mut [[f64; 3]],
        history: &mut [f64],
        volumetric: &mut [f64],
        energy: &mut [f64],
        want_energy: bool,
    ) {
        let Assembly {
            chunk,
            slots,
            ranges,
            slot_particle,
            chunk_slots,
            slot_u,
            slot_f,
            ..
        } = self;
        let (chunk, rc, ndof, u) = (*chunk, ranges[index], input.ndof, input.u);
        let h = mat.history_len();
        let stride = rc.pad * ndof;
        let span = rc.slot_base * ndof..(rc.slot_base + rc.chunks * rc.pad) * ndof;
        // One stored-energy partial per chunk, written when `want_energy`.
        assert_eq!(energy.len(), rc.chunks, "one energy partial per chunk");
        assert_eq!(at.len(), rc.chunks, "one position per chunk");
        let used = !volumetric.is_empty();
        assert!(
            !used || volumetric.len() == range.end - range.start,
            "one A l t_V per facet"
        );
        let layout = RangeLayout {
            chunk,
            facets: range.end - range.start,
            at,
            end: first + sigma.len(),
            h,
            stride,
            volumetric: used,
        };
        assert_eq!(
            history.len(),
            h * sigma.len(),
            "history of the stored facets"
        );
        // A distributed run that rebalances times every chunk it evaluates.
        let timer = input.owner.and_then(|x| x.owners()).filter(|o| o.timing());
        // Chunk `w.c0` alone.
        let run = |w: ChunkSpan<'_>| {
            let c = w.c0;
            let n = chunk.min(layout.facets - c * chunk);
            let evaluated = input.owner.is_none_or(|x| x.owns(rc.first_chunk + c));
            if at[c] == NOT_STORED {
                assert!(
                    !evaluated,
                    "chunk {} is evaluated here but not stored",
                    rc.first_chunk + c
                );
                return;
            }
            if !evaluated {
                return;
            }
            debug_assert_eq!(w.sigma.len(), n, "a stored chunk's facets");
            let clock = timer.map(|_| std::time::Instant::now());
            let (a, b) = (at[c], at[c] + n);
            let used = chunk_slots[rc.first_chunk + c] as usize;
            let at = rc.slot_base + c * rc.pad;
            let su = &mut w.slot_u[..used * ndof];
            let sf = &mut w.slot_f[..used * ndof];
            let sp = &slot_particle[at..at + used];
            if ndof == 6 {
                gather_slots::<6>(su, sf, sp, u);
            } else {
                gather_slots::<3>(su, sf, sp, u);
            }
            let work = Chunk {
                facets: input.facets.slice(a, b),
                slots: &slots[a..b],
                u: su,
                eps_v: input.eps_v,
                dt: input.dt,
            };
            mat.update_chunk(
                &work,
                ndof,
                w.history,
                w.sigma,
                w.volumetric,
                sf,
                want_energy.then_some(&mut w.energy[0]),
            );
            if let (Some(o), Some(t)) = (timer, clock) {
                o.add_time(rc.first_chunk + c, t.elapsed().as_nanos() as u64);
            }
        };
        let all = ChunkSpan {
            c0: 0,
            c1: rc.chunks,
            sigma,
            history,
            volumetric,
            slot_u: &mut slot_u[span.clone()],
            slot_f: &mut slot_f[span],
            energy,
        };
        if input.parallel {
            // Halves on the pool down to single chunks (the same chunks, the same bits).
            fn halves(w: ChunkSpan<'_>, l: &RangeLayout<'_>, run: &(dyn Fn(ChunkSpan<'_>) + Sync)) {
                if w.c1 - w.c0 <= 1 {
                    if w.c1 > w.c0 {
                        run(w);
                    }
                    return;
                }
                let mid = w.c0 + (w.c1 - w.c0) / 2;
                let (a, b) = w.split(mid, l);
                rayon::join(|| halves(a, l, run), || halves(b, l, run));
            }
            halves(all, &layout, &run);
        } else {
            let mut rest = all;
            while rest.c1 > rest.c0 {
                let mid = rest.c0 + 1;
                let (one, r) = rest.split(mid, &layout);
                run(one);
                rest = r;
            }
        }
    }

    /// Per slot (chunks padded to their range's `pad`): the local particle, `u32::MAX` for
    /// padding; chunk `c`'s used slots are [`Assembly::chunk_force_span`]`(c, 1)`.
    pub fn slot_particles(&self) -> &[u32] {
        &self.slot_particle
    }

    /// The values of chunk `chunk`'s slot forces in the slot-force buffer (`ndof` per used
    /// slot): what its owner sends in a distributed run.
    pub fn chunk_force_span(&self, chunk: usize, ndof: usize) -> std::ops::Range<usize> {
        let rc = self
            .ranges
            .iter()
            .rfind(|rc| rc.first_chunk <= chunk)
            .expect("chunk of a range");
        let at = rc.slot_base + (chunk - rc.first_chunk) * rc.pad;
        at * ndof..(at + self.chunk_slots[chunk] as usize) * ndof
    }

    /// The slot forces of the last evaluation (read and completed by a distributed run's
    /// exchange).
    pub(crate) fn slot_forces_mut(&mut self) -> &mut [f64] {
        &mut self.slot_f
    }

    /// Step 3 of a force evaluation: `f_int` of every particle is the sum of its slots in
    /// chunk order.
    pub(crate) fn sum_forces(&self, ndof: usize, f_int: &mut [f64], parallel: bool) {
        let (offsets, entries, sf) = (
            &self.part_offsets[..],
            &self.part_slots[..],
            &self.slot_f[..],
        );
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

    /// [`Assembly::sum_forces`] for the particles `particles` only (the ones an
    /// owner-computes rank advances, [`crate::dist::owner`]); the other forces are left as
    /// they are. The same bits per particle.
    pub(crate) fn sum_forces_of(
        &self,
        ndof: usize,
        f_int: &mut [f64],
        particles: std::ops::Range<usize>,
    ) {
        let (offsets, entries, sf) = (
            &self.part_offsets[..],
            &self.part_slots[..],
            &self.slot_f[..],
        );
        let block = &mut f_int[particles.start * ndof..particles.end * ndof];
        if ndof == 6 {
            sum_slots::<6>(particles.start, block, offsets, entries, sf);
        } else {
            sum_slots::<3>(particles.start, block, offsets, entries, sf);
        }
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
        out.copy_from_slice(&slot_sum::<N>(
            &entries[offsets[p] as usize..offsets[p + 1] as usize],
            sf,
        ));
    }
}

/// The sum of the slots `entries` of `sf` (`N` values each), in the order of `entries`,
/// starting from +0: one particle's internal force. The one definition of that sum, shared by
/// [`Assembly::sum_forces`] and a distributed run's finished sums
/// ([`crate::dist::ForcePlan`]).
#[inline]
pub(crate) fn slot_sum<const N: usize>(entries: &[u32], sf: &[f64]) -> [f64; N] {
    let mut acc = [0.0; N];
    for &s in entries {
        let v = &sf[s as usize * N..s as usize * N + N];
        for k in 0..N {
            acc[k] += v[k];
        }
    }
    acc
}

/// The cube in which points are quantised for their Morton keys (a domain's facet centroids
/// for its facet order; all the model's particles for the particle numbering and the
/// partition): the bounding box's lower corner and the inverse of its largest extent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MortonCube {
    /// Lower corner [m].
    lo: DVec3,
    /// 1 / edge of the cube [1/m] (0 when the points coincide or are not finite).
    scale: f64,
}

impl MortonCube {
    /// The cube around `points`.
    pub fn around(points: impl Iterator<Item = DVec3>) -> Self {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for c in points {
            lo = lo.min(c);
            hi = hi.max(c);
        }
        let extent = (hi - lo).max_element();
        let scale = if extent > 0.0 && extent.is_finite() {
            1.0 / extent
        } else {
            0.0
        };
        MortonCube { lo, scale }
    }

    /// Morton key of `p`: its position in the cube, 21 bits per axis.
    #[inline]
    pub fn key(&self, p: DVec3) -> u64 {
        let q = (p - self.lo) * self.scale;
        let cell = |v: f64| (v.clamp(0.0, 1.0) * MORTON_MAX as f64) as u64;
        morton_key([cell(q.x), cell(q.y), cell(q.z)])
    }

    /// The facets of `ids` (model ids) that lie in `range`, as (key, id) in Morton order of
    /// their `centroid`s, ties in model order, into `order` (cleared first).
    pub(crate) fn sort_range(
        &self,
        ids: &[u32],
        range: &MaterialRange,
        centroid: &[DVec3],
        order: &mut Vec<(u64, u32)>,
    ) {
        order.clear();
        order.extend(
            ids.iter()
                .filter(|&&k| (k as usize) >= range.start && (k as usize) < range.end)
                .map(|&k| (self.key(centroid[k as usize]), k)),
        );
        order.sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Facets with only their particle pairs set (all the layout reads).
    fn pairs(p: &[(u32, u32)]) -> FacetSet {
        FacetSet {
            i: p.iter().map(|q| q.0).collect(),
            j: p.iter().map(|q| q.1).collect(),
            ..FacetSet::default()
        }
    }

    fn range(material: usize, start: usize, end: usize) -> MaterialRange {
        MaterialRange {
            material,
            start,
            end,
            history_offset: 0,
        }
    }

    #[test]
    fn slots_map_back_to_the_particles_and_every_slot_is_summed_once() {
        // Two ranges; the second spans many chunks (chunk_len is MAX_CHUNK from 48 MAX_CHUNK
        // / 2 facets on, so use a long second range).
        let np = 500;
        let mut p: Vec<(u32, u32)> = (0..40).map(|k| (k % 7, 7 + k % 11)).collect();
        p.extend((0..25 * MAX_CHUNK as u32 + 5).map(|k| (k % np, (k * 31 + 3) % np)));
        let facets = pairs(&p);
        let ranges = [range(0, 0, 40), range(1, 40, p.len())];
        let a = Assembly::build(np as usize, 6, &facets, &ranges);
        assert_eq!(a.chunk, MAX_CHUNK);
        assert_eq!(a.ranges.len(), 2);
        assert_eq!(a.ranges[0].chunks, 1);
        assert_eq!(a.ranges[1].chunks, 26);
        assert_eq!(a.n_chunks(), 27);
        for (r, rc) in ranges.iter().zip(&a.ranges) {
            for c in 0..rc.chunks {
                let used = a.chunk_slots[rc.first_chunk + c] as usize;
                assert!(used <= rc.pad);
                let at = rc.slot_base + c * rc.pad;
                let sp = &a.slot_particle[at..at + rc.pad];
                assert!(sp[used..].iter().all(|&q| q == u32::MAX), "padding");
                let (fa, fb) = (
                    r.start + c * a.chunk,
                    (r.start + (c + 1) * a.chunk).min(r.end),
                );
                for k in fa..fb {
                    let [si, sj] = a.slots[k];
                    assert_eq!(sp[si as usize], facets.i[k], "facet {k} slot i");
                    assert_eq!(sp[sj as usize], facets.j[k], "facet {k} slot j");
                }
            }
        }
        // CSR: each used slot appears once, under its own particle, in ascending order.
        let mut seen = vec![false; a.slot_particle.len()];
        for q in 0..np as usize {
            let own = &a.part_slots[a.part_offsets[q] as usize..a.part_offsets[q + 1] as usize];
            assert!(own.windows(2).all(|w| w[0] < w[1]));
            for &s in own {
                assert_eq!(a.slot_particle[s as usize], q as u32);
                assert!(!std::mem::replace(&mut seen[s as usize], true));
            }
        }
        let used: usize = a.chunk_slots.iter().map(|&u| u as usize).sum();
        assert_eq!(a.n_slots(), used);
        assert_eq!(seen.iter().filter(|&&s| s).count(), used);
    }

    #[test]
    fn morton_sort_keeps_the_range_and_orders_by_key_then_id() {
        let centroid: Vec<DVec3> = [
            (0.9, 0.9, 0.9),
            (0.0, 0.0, 0.0),
            (0.1, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            (0.5, 0.5, 0.5),
        ]
        .iter()
        .map(|&(x, y, z)| DVec3::new(x, y, z))
        .collect();
        let cube = MortonCube::around(centroid.iter().copied());
        let mut order = vec![(7, 7)];
        cube.sort_range(&[4, 3, 1, 0, 2], &range(0, 1, 5), &centroid, &mut order);
        let ids: Vec<u32> = order.iter().map(|o| o.1).collect();
        // Facet 0 is outside the range; 1 and 3 share a key (ties by id); 2 is next along x.
        assert_eq!(ids, [1, 3, 2, 4]);
        assert_eq!(cube.key(centroid[1]), 0);
        assert_eq!(cube.key(DVec3::splat(0.9)), (1u64 << 63) - 1);
    }
}
