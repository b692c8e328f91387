//! What the ranks of a distributed run send each other after a force evaluation: the slot
//! forces the others need, and no more ([`ForcePlan`]).
//!
//! A particle's internal force is the sum of its slots in slot order (chunk order), starting
//! from +0 ([`Assembly::sum_forces`]). Every rank holds the whole state, so every rank needs
//! every particle's force. Two kinds of particle:
//!
//! * **Interior** to a rank: every slot of the particle lies in chunks of that one rank. The
//!   rank sends the finished sum S (`ndof` values) instead of the slots; a receiver writes S
//!   into the particle's first slot and +0 into the others, so its own sum
//!   ((0 + S) + 0) + … is S bit for bit: 0 + S = S and S + 0 = S for every S a sum started at
//!   +0 can give (it is never −0 under rounding to nearest; NaN and ±∞ pass through).
//! * **Boundary**: its slots lie in chunks of several ranks. Each owner sends those slots, and
//!   every rank sums them in slot order as a single process does.
//!
//! On a partition of contiguous Morton ranges almost every particle is interior, and a
//! particle has 2–3 slots on average, so a rank sends about `ndof` values per particle it owns
//! instead of `ndof` per slot: the bytes of an exchange fall by the slots-per-particle ratio.

use crate::model::assembly::slot_sum;
use crate::model::Assembly;

/// Per slot of `assembly`: the owner of its chunk (`owners`, per chunk, a rank below
/// `ranks`); `u32::MAX` for the padding slots.
pub(crate) fn slot_owners(assembly: &Assembly, owners: &[u32], ranks: usize) -> Vec<u32> {
    let mut slot_rank = vec![u32::MAX; assembly.slot_particle.len()];
    for (c, &o) in owners.iter().enumerate() {
        assert!(
            (o as usize) < ranks,
            "chunk {c}: owner {o} of {ranks} ranks"
        );
        slot_rank[assembly.chunk_force_span(c, 1)].fill(o);
    }
    slot_rank
}

/// The force values every rank sends after a force evaluation of one domain, in a fixed order
/// every rank knows (a function of the assembly and the chunk owners alone).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ForcePlan {
    /// Values per particle (3 or 6).
    ndof: usize,
    /// Per rank: the slots it sends (boundary particles' slots in its chunks), ascending.
    slots: Vec<Vec<u32>>,
    /// Per rank: start of each interior particle's slots in `sum_slots` (CSR, one more entry
    /// than the rank's interior particles).
    sum_offsets: Vec<Vec<u32>>,
    /// Per rank: the slots of its interior particles, particle by particle (ascending
    /// particles), each particle's slots ascending: the summation order.
    sum_slots: Vec<Vec<u32>>,
}

impl ForcePlan {
    /// The plan of `assembly` with its chunks owned by `owners` (per chunk, a rank below
    /// `ranks`), `ndof` values per particle.
    pub fn new(assembly: &Assembly, owners: &[u32], ranks: usize, ndof: usize) -> Self {
        assert_eq!(owners.len(), assembly.n_chunks(), "one owner per chunk");
        assert!(ndof == 3 || ndof == 6, "3 or 6 DOFs per particle");
        let slot_rank = slot_owners(assembly, owners, ranks);
        let off = &assembly.part_offsets;
        let np = off.len() - 1;
        let mut interior = vec![false; np];
        let mut sum_offsets = vec![vec![0u32]; ranks];
        let mut sum_slots = vec![Vec::new(); ranks];
        for (p, is) in interior.iter_mut().enumerate() {
            let e = &assembly.part_slots[off[p] as usize..off[p + 1] as usize];
            let Some(&first) = e.first() else { continue };
            let r = slot_rank[first as usize];
            if e.iter().all(|&s| slot_rank[s as usize] == r) {
                *is = true;
                sum_slots[r as usize].extend_from_slice(e);
                sum_offsets[r as usize].push(sum_slots[r as usize].len() as u32);
            }
        }
        let mut slots = vec![Vec::new(); ranks];
        for (s, (&p, &r)) in assembly.slot_particle.iter().zip(&slot_rank).enumerate() {
            if p != u32::MAX && !interior[p as usize] {
                slots[r as usize].push(s as u32);
            }
        }
        ForcePlan {
            ndof,
            slots,
            sum_offsets,
            sum_slots,
        }
    }

    /// Values `rank` sends after each force evaluation.
    pub fn len(&self, rank: usize) -> usize {
        (self.slots[rank].len() + self.sum_offsets[rank].len() - 1) * self.ndof
    }

    /// Interior particles of `rank` (whose finished sums it sends).
    pub fn interior(&self, rank: usize) -> usize {
        self.sum_offsets[rank].len() - 1
    }

    /// Append what `rank` sends, from its slot forces `slot_f` (the assembly's buffer after
    /// it evaluated its chunks), to `out`: its boundary slots, then its interior particles'
    /// sums. Allocates nothing when `out` has the capacity.
    pub fn pack(&self, rank: usize, slot_f: &[f64], out: &mut Vec<f64>) {
        let n = self.ndof;
        for &s in &self.slots[rank] {
            out.extend_from_slice(&slot_f[s as usize * n..s as usize * n + n]);
        }
        let (off, e) = (&self.sum_offsets[rank], &self.sum_slots[rank]);
        for w in off.windows(2) {
            let slots = &e[w[0] as usize..w[1] as usize];
            if n == 6 {
                out.extend_from_slice(&slot_sum::<6>(slots, slot_f));
            } else {
                out.extend_from_slice(&slot_sum::<3>(slots, slot_f));
            }
        }
    }

    /// Write what `rank` sent (`data`, [`ForcePlan::pack`]'s values) into the slot forces
    /// `slot_f` of a rank that does not own `rank`'s chunks, so that its sums give the
    /// single-process forces (see the module docs).
    pub fn unpack(&self, rank: usize, data: &[f64], slot_f: &mut [f64]) {
        let n = self.ndof;
        assert_eq!(data.len(), self.len(rank), "values from rank {rank}");
        let (boundary, sums) = data.split_at(self.slots[rank].len() * n);
        for (&s, v) in self.slots[rank].iter().zip(boundary.chunks_exact(n)) {
            slot_f[s as usize * n..s as usize * n + n].copy_from_slice(v);
        }
        let (off, e) = (&self.sum_offsets[rank], &self.sum_slots[rank]);
        for (w, v) in off.windows(2).zip(sums.chunks_exact(n)) {
            let slots = &e[w[0] as usize..w[1] as usize];
            let first = slots[0] as usize * n;
            slot_f[first..first + n].copy_from_slice(v);
            for &s in &slots[1..] {
                slot_f[s as usize * n..s as usize * n + n].fill(0.0);
            }
        }
    }
}
