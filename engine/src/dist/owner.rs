//! Owner-computes integration (DESIGN §11): each rank advances the particles it owns, not
//! every particle, and exchanges with its neighbours only what their facets and forces need.
//!
//! A rank owns one contiguous range of a domain's particles (a Morton key range,
//! [`super::Decomposition::owned_range`]). Per step of the domain:
//!
//! 1. **Predictor** on the DOFs it *advances* ([`Advance::advanced`]): its own particles, and
//!    the particles of the tail of the last 512-DOF chunk that starts in its range (up to
//!    ⌈511 / ndof⌉ particles of the next rank). Every chunk of the per-DOF sums' fixed tree
//!    ([`crate::explicit::chunk_tree`]) then lies whole on the rank that owns its first DOF,
//!    which sums it as one process does; the few DOFs two ranks advance get the same bits on
//!    both (the same inputs, the same arithmetic).
//! 2. **Halo**: the u, θ of the particles its chunks' facets touch but that it does not
//!    advance come from their owners ([`OwnerPlan::recv_u`], sent as the owner's
//!    [`OwnerPlan::send_u`]).
//! 3. **Forces**: it evaluates its chunks; the slot forces of other ranks' chunks on the
//!    particles it advances come from those ranks ([`OwnerPlan::recv_slots`]); it sums the
//!    slots of every particle it advances in slot order: the one-process forces.
//! 4. **Corrector** on the DOFs it advances; every work sum and kinetic energy is the tree's
//!    sum from every rank's [`crate::dist::sums::TreePiece`]s of the chunks that start in its
//!    DOF range ([`Advance::chunks`]).
//!
//! The state of the particles a rank neither owns nor advances is stale on it; the run loop
//! gathers the state ([`crate::model::Domain::gather_state`]) before it records (the
//! monitors' DOFs) or writes a snapshot (the whole state); a checkpoint's pieces hold the DOFs
//! each rank advances ([`crate::checkpoint`]). What a rank sends per step is its halo: the u of its
//! particles its neighbours' facets touch, and the slot forces of its chunks on their
//! particles — a surface, not the whole model.

use super::sums::{chunks_starting_in, n_chunks};
use crate::model::{Assembly, Domain};
use std::ops::Range;

/// A collective in an owner-computes run: the owners of the DOFs `dofs` of domain `d` (one per
/// item: an interface's multipliers) share their `values`, so that every rank holds every
/// item's, as one process does ([`super::ChunkExchange::all_gather_rows`]). Nothing outside an
/// owner-computes run.
pub fn share_owned(d: &Domain, dofs: &[usize], values: &mut [f64]) {
    let Some((x, a)) = d.owner_computes() else {
        return;
    };
    let nd = d.ndof;
    let mut mine = Vec::new();
    for (i, (&v, &dof)) in values.iter().zip(dofs).enumerate() {
        if a.owned.contains(&(dof / nd)) {
            mine.extend([i as f64, v]);
        }
    }
    let rows = x.all_gather_rows(&mine, 2);
    assert_eq!(rows.len() / 2, values.len(), "every item's value once");
    for r in rows.chunks_exact(2) {
        values[r[0] as usize] = r[1];
    }
}

/// Gathered rows of `width` values ([`super::ChunkExchange::all_gather_rows`]) in which each
/// rank also gave one row of key −1 carrying its maxima of `K` non-negative values (an
/// interface's velocity jump and drift): those rows sort first. Returns the maxima over the
/// ranks (from 0; any order gives the same) and the other rows, in key order.
pub fn rank_maxima<const K: usize>(rows: &[f64], width: usize) -> ([f64; K], &[f64]) {
    let mut maxima = [0.0f64; K];
    let mut at = 0;
    for r in rows.chunks_exact(width).take_while(|r| r[0] < 0.0) {
        for (m, &v) in maxima.iter_mut().zip(&r[1..=K]) {
            *m = m.max(v);
        }
        at += width;
    }
    (maxima, &rows[at..])
}

/// What one rank advances of a domain, and which per-DOF chunk sums it gives.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Advance {
    /// The local particles it owns.
    pub owned: Range<usize>,
    /// The local particles it advances: `owned`, then those of the tail of the last DOF chunk
    /// that starts in the owned DOFs.
    pub advanced: Range<usize>,
    /// The DOF chunks ([`crate::explicit::DOF_CHUNK`] DOFs each) that start in its owned
    /// DOFs: each lies inside the advanced DOFs.
    pub chunks: Range<usize>,
}

impl Advance {
    /// The advance of a rank that owns the particles `owned` of a domain of `n_particles`
    /// particles with `ndof` DOFs each.
    pub fn of(owned: Range<usize>, n_particles: usize, ndof: usize) -> Self {
        let n = n_particles * ndof;
        let dofs = owned.start * ndof..owned.end * ndof;
        let chunks = chunks_starting_in(dofs.clone(), n);
        let end = if chunks.is_empty() {
            dofs.end
        } else {
            (chunks.end * crate::explicit::DOF_CHUNK).min(n)
        };
        Advance {
            advanced: owned.start..end.div_ceil(ndof).max(owned.end),
            owned,
            chunks,
        }
    }

    /// The DOFs it advances.
    pub fn advanced_dofs(&self, ndof: usize) -> Range<usize> {
        self.advanced.start * ndof..self.advanced.end * ndof
    }

    /// The DOFs it owns.
    pub fn owned_dofs(&self, ndof: usize) -> Range<usize> {
        self.owned.start * ndof..self.owned.end * ndof
    }
}

/// What a domain's facets read besides their slots' particles, for [`OwnerPlan::new`] (a
/// rank keeps it to rebuild its plan when chunks move).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Reads {
    /// Per chunk: the particles of the tets its facets read ε_V from
    /// ([`crate::model::Domain::chunk_tet_particles`]; empty: none).
    pub chunk_particles: Vec<Vec<u32>>,
    /// Per facet: the tet whose volumetric forces its A ℓ t_V enters (a facet of a law with a
    /// volumetric stress), else [`crate::mesh::NO_TET`]; empty when no law has one.
    pub facet_tet: Vec<u32>,
    /// The tets' particles (local ids; empty when `facet_tet` is).
    pub tets: Vec<[u32; 4]>,
    /// Per chunk: its facet range (empty when `facet_tet` is).
    pub chunk_facets: Vec<Range<usize>>,
}

impl Reads {
    /// The reads of `domain` (before [`crate::model::Domain::keep_own_chunks`] or after).
    pub fn of(domain: &crate::model::Domain) -> Self {
        let chunk_particles = domain.chunk_tet_particles();
        if !domain.has_volumetric_stress() {
            return Reads {
                chunk_particles,
                ..Reads::default()
            };
        }
        Reads {
            chunk_particles,
            facet_tet: domain.volumetric_facet_tets(),
            tets: domain.tet_vertices().to_vec(),
            chunk_facets: domain.chunk_facets(),
        }
    }
}

/// The exchanges of one rank of an owner-computes run on one domain: a function of the
/// assembly, the chunk owners and the particle ranges alone, so the lists of every pair of
/// ranks agree (what r sends q is what q receives from r, in the same order).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct OwnerPlan {
    /// This rank.
    pub rank: u32,
    /// DOFs per particle.
    pub ndof: usize,
    /// What it advances.
    pub advance: Advance,
    /// Number of DOF chunks of the domain.
    pub total_chunks: usize,
    /// Per rank q: the particles it owns whose u, θ go to q (ascending; empty for itself).
    pub send_u: Vec<Vec<u32>>,
    /// Per rank q: the particles whose u, θ come from q (ascending; empty for itself).
    pub recv_u: Vec<Vec<u32>>,
    /// Per rank q: the slots of its chunks whose forces go to q.
    pub send_slots: Vec<Vec<u32>>,
    /// Per rank q: the slots of q's chunks whose forces come from q.
    pub recv_slots: Vec<Vec<u32>>,
    /// Per rank q: the facets of its chunks (ascending) whose A ℓ t_V go to q: those of the
    /// tets at a particle q advances (a law with a volumetric stress; empty otherwise).
    pub send_tv: Vec<Vec<u32>>,
    /// Per rank q: the facets of q's chunks whose A ℓ t_V come from q.
    pub recv_tv: Vec<Vec<u32>>,
}

impl OwnerPlan {
    /// The plan of `rank` for a domain laid out by `assembly` (`ndof` DOFs per particle, its
    /// chunks owned by `chunk_owner`) whose particles the ranks own in the ranges `owned`
    /// (per rank, tiling the particles in rank order), its facets reading `reads` besides
    /// their slots.
    pub fn new(
        assembly: &Assembly,
        chunk_owner: &[u32],
        reads: &Reads,
        owned: &[Range<usize>],
        ndof: usize,
        rank: u32,
    ) -> Self {
        let chunk_reads = &reads.chunk_particles[..];
        let ranks = owned.len();
        let np = assembly.part_offsets.len() - 1;
        assert_eq!(
            chunk_owner.len(),
            assembly.n_chunks(),
            "one owner per chunk"
        );
        assert!((rank as usize) < ranks, "rank {rank} of {ranks} ranks");
        let mut at = 0;
        for (q, r) in owned.iter().enumerate() {
            assert_eq!(
                r.start,
                at,
                "rank {q}'s particles follow rank {}'s",
                q.max(1) - 1
            );
            at = r.end;
        }
        assert_eq!(at, np, "the ranks' particles tile the domain's {np}");
        let advance: Vec<Advance> = owned
            .iter()
            .map(|r| Advance::of(r.clone(), np, ndof))
            .collect();
        let owner_of = |p: usize| owned.partition_point(|r| r.end <= p) as u32;
        let slot_rank = super::forces::slot_owners(assembly, chunk_owner, ranks);
        assert!(
            chunk_reads.is_empty() || chunk_reads.len() == chunk_owner.len(),
            "the particles read per chunk, or none"
        );
        let chunks_of = super::chunks_by_rank(chunk_owner, ranks);
        // Rank q needs the u of the particles its chunks touch that it does not advance
        // (a pass over q's chunks only: every rank's lists cost one pass over the slots).
        let ghosts_of = |q: u32| -> Vec<u32> {
            let adv = &advance[q as usize].advanced;
            let mut g: Vec<u32> = chunks_of[q as usize]
                .iter()
                .flat_map(|&c| {
                    let slots = &assembly.slot_particle[assembly.chunk_force_span(c, 1)];
                    let reads = chunk_reads.get(c).map_or(&[][..], |r| &r[..]);
                    slots.iter().chain(reads).copied()
                })
                .filter(|&p| p != u32::MAX && !adv.contains(&(p as usize)))
                .collect();
            g.sort_unstable();
            g.dedup();
            g
        };
        // The slots of rank `from`'s chunks on the particles rank `to` advances, particle by
        // particle (ascending), each particle's slots ascending.
        let slots_between = |from: u32, to: u32| -> Vec<u32> {
            let off = &assembly.part_offsets;
            advance[to as usize]
                .advanced
                .clone()
                .flat_map(|p| &assembly.part_slots[off[p] as usize..off[p + 1] as usize])
                .copied()
                .filter(|&s| slot_rank[s as usize] == from)
                .collect()
        };
        let mut plan = OwnerPlan {
            rank,
            ndof,
            advance: advance[rank as usize].clone(),
            total_chunks: n_chunks(np * ndof),
            send_u: vec![Vec::new(); ranks],
            recv_u: vec![Vec::new(); ranks],
            send_slots: vec![Vec::new(); ranks],
            recv_slots: vec![Vec::new(); ranks],
            send_tv: vec![Vec::new(); ranks],
            recv_tv: vec![Vec::new(); ranks],
        };
        if !reads.facet_tet.is_empty() {
            // Per tet: the ranks that advance one of its particles (ascending, each once).
            let mut tet_ranks: Vec<Vec<u32>> = vec![Vec::new(); reads.tets.len()];
            for (t, rs) in tet_ranks.iter_mut().enumerate() {
                for &p in &reads.tets[t] {
                    for (q, a) in advance.iter().enumerate() {
                        if a.advanced.contains(&(p as usize)) && !rs.contains(&(q as u32)) {
                            rs.push(q as u32);
                        }
                    }
                }
                rs.sort_unstable();
            }
            for (c, facets) in reads.chunk_facets.iter().enumerate() {
                let o = chunk_owner[c];
                for f in facets.clone() {
                    let t = reads.facet_tet[f];
                    if t == crate::mesh::NO_TET {
                        continue;
                    }
                    for &q in &tet_ranks[t as usize] {
                        if q == o {
                            continue;
                        }
                        if o == rank {
                            plan.send_tv[q as usize].push(f as u32);
                        } else if q == rank {
                            plan.recv_tv[o as usize].push(f as u32);
                        }
                    }
                }
            }
        }
        for p in ghosts_of(rank) {
            plan.recv_u[owner_of(p as usize) as usize].push(p);
        }
        for q in (0..ranks as u32).filter(|&q| q != rank) {
            plan.send_u[q as usize] = ghosts_of(q)
                .into_iter()
                .filter(|&p| owner_of(p as usize) == rank)
                .collect();
            plan.send_slots[q as usize] = slots_between(rank, q);
            plan.recv_slots[q as usize] = slots_between(q, rank);
        }
        plan
    }

    /// Append the u, θ this rank sends rank `q` (from its displacements `u`) to `out`.
    pub fn pack_u(&self, q: usize, u: &[f64], out: &mut Vec<f64>) {
        pack_rows(&self.send_u[q], self.ndof, u, out);
    }

    /// Write the u, θ received from rank `q` into `u`.
    pub fn unpack_u(&self, q: usize, data: &[f64], u: &mut [f64]) {
        assert_eq!(
            data.len(),
            self.recv_u[q].len() * self.ndof,
            "u, θ from rank {q}"
        );
        unpack_rows(&self.recv_u[q], self.ndof, data, u);
    }

    /// Append the slot forces this rank sends rank `q` (from its slot-force buffer `slot_f`).
    pub fn pack_slots(&self, q: usize, slot_f: &[f64], out: &mut Vec<f64>) {
        pack_rows(&self.send_slots[q], self.ndof, slot_f, out);
    }

    /// Write the slot forces received from rank `q` into `slot_f`.
    pub fn unpack_slots(&self, q: usize, data: &[f64], slot_f: &mut [f64]) {
        assert_eq!(
            data.len(),
            self.recv_slots[q].len() * self.ndof,
            "slot forces from rank {q}"
        );
        unpack_rows(&self.recv_slots[q], self.ndof, data, slot_f);
    }

    /// Append the A ℓ t_V this rank sends rank `q` (from the domain's per-facet buffer).
    pub fn pack_tv(&self, q: usize, facet_tv: &[f64], out: &mut Vec<f64>) {
        out.extend(self.send_tv[q].iter().map(|&f| facet_tv[f as usize]));
    }

    /// Write the A ℓ t_V received from rank `q` into the per-facet buffer.
    pub fn unpack_tv(&self, q: usize, data: &[f64], facet_tv: &mut [f64]) {
        assert_eq!(data.len(), self.recv_tv[q].len(), "A ℓ t_V from rank {q}");
        for (&f, &v) in self.recv_tv[q].iter().zip(data) {
            facet_tv[f as usize] = v;
        }
    }

    /// Values this rank sends per force evaluation (u, θ of its halo, slot forces, A ℓ t_V).
    pub fn values_sent(&self) -> usize {
        let n = self.ndof;
        self.send_u.iter().map(Vec::len).sum::<usize>() * n
            + self.send_slots.iter().map(Vec::len).sum::<usize>() * n
            + self.send_tv.iter().map(Vec::len).sum::<usize>()
    }
}

/// Append rows `rows` (`n` values each) of `src` to `out`.
fn pack_rows(rows: &[u32], n: usize, src: &[f64], out: &mut Vec<f64>) {
    for &r in rows {
        out.extend_from_slice(&src[r as usize * n..r as usize * n + n]);
    }
}

/// Write `data` (`n` values per row) into rows `rows` of `dst`.
fn unpack_rows(rows: &[u32], n: usize, data: &[f64], dst: &mut [f64]) {
    for (&r, v) in rows.iter().zip(data.chunks_exact(n)) {
        dst[r as usize * n..r as usize * n + n].copy_from_slice(v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rank_advances_to_the_end_of_its_last_chunk_in_whole_particles() {
        // 1000 particles × 6 DOFs = 6000 DOFs, 12 chunks (the last of 368 DOFs).
        let a = Advance::of(100..300, 1000, 6);
        // DOFs 600..1800: chunks starting there are 2 (1024) and 3 (1536); the last ends at
        // DOF 2048, inside particle 341 (DOFs 2046..2052).
        assert_eq!(a.chunks, 2..4);
        assert_eq!(a.advanced, 100..342);
        // The last rank: its last chunk ends with the domain.
        let a = Advance::of(900..1000, 1000, 6);
        assert_eq!(a.chunks, 11..12);
        assert_eq!(a.advanced, 900..1000);
        // A rank inside one chunk starts none and advances only its own.
        let a = Advance::of(90..100, 1000, 6);
        assert_eq!(a.chunks, 2..2);
        assert_eq!(a.advanced, 90..100);
        // No particles.
        let a = Advance::of(50..50, 1000, 3);
        assert!(a.chunks.is_empty() && a.advanced.is_empty());
    }
}
