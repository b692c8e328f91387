//! The per-DOF sums of the one-process run, assembled from pieces computed on several ranks.
//!
//! Every sum over a domain's DOFs (the work increments of the explicit passes, the kinetic
//! energies) runs on one fixed tree ([`crate::explicit::chunk_tree`]): chunks of
//! [`DOF_CHUNK`] DOFs, summed in order within a leaf of at most [`LEAF_CHUNKS`] chunks, leaves
//! added pairwise (a node of c chunks splits after ⌊c/2⌋). The tree depends on the DOF count
//! alone. A rank that owns a contiguous range of the DOFs (its particles' Morton key range,
//! [`super::Decomposition::particle_cuts`]) holds every chunk that starts in its range: under
//! owner-computes ([`super::owner`]) it also advances the DOFs of its last chunk that the next
//! rank owns (a chunk's lanes accumulate term after term, so its sum cannot be split); it then sums
//! the largest tree nodes inside its chunks itself and gives the others a few
//! [`TreePiece`]s: those nodes, and single chunk sums where its range cuts a leaf (a leaf too
//! adds chunk after chunk). [`from_pieces`] evaluates the tree from the pieces of every rank:
//! the one-process bits, for O(log n) values per rank instead of every chunk.

use crate::explicit::{DOF_CHUNK, LEAF_CHUNKS};
use std::ops::Range;

/// The sum of a node of the tree or of one chunk: chunks `chunks` of the domain's DOFs.
#[derive(Clone, Debug, PartialEq)]
pub struct TreePiece<const K: usize> {
    /// The chunks it sums (a tree node's, or one chunk of a leaf).
    pub chunks: Range<u32>,
    /// Its `K` sums.
    pub sum: [f64; K],
}

impl TreePiece<3> {
    /// The piece as 5 values (its chunk range, exact in an f64, and its sums), as
    /// [`super::ChunkExchange::reduce`] sends it.
    pub fn values(&self) -> [f64; 5] {
        let [a, b, c] = self.sum;
        [
            f64::from(self.chunks.start),
            f64::from(self.chunks.end),
            a,
            b,
            c,
        ]
    }

    /// The piece from its [`TreePiece::values`].
    pub fn from_values(v: &[f64]) -> Self {
        TreePiece {
            chunks: v[0] as u32..v[1] as u32,
            sum: [v[2], v[3], v[4]],
        }
    }
}

/// Number of chunks of `n` DOFs.
pub fn n_chunks(n: usize) -> usize {
    n.div_ceil(DOF_CHUNK)
}

/// The chunks whose first DOF lies in the DOF range `dofs` of a domain of `n` DOFs: those a
/// rank owning `dofs` sums.
pub fn chunks_starting_in(dofs: Range<usize>, n: usize) -> Range<usize> {
    let start = dofs.start.div_ceil(DOF_CHUNK);
    let end = dofs.end.min(n).div_ceil(DOF_CHUNK);
    start..end.max(start)
}

/// The sum of tree node `a..b` (chunk indices) from the chunk sums `chunk`: the one
/// definition of the tree's order.
pub(crate) fn node<const K: usize>(
    a: usize,
    b: usize,
    chunk: &mut dyn FnMut(usize) -> [f64; K],
) -> [f64; K] {
    if b - a <= LEAF_CHUNKS {
        let mut sum = [0.0; K];
        for c in a..b {
            for (s, w) in sum.iter_mut().zip(chunk(c)) {
                *s += w;
            }
        }
        return sum;
    }
    let m = a + (b - a) / 2;
    let l = node(a, m, chunk);
    let r = node(m, b, chunk);
    std::array::from_fn(|s| l[s] + r[s])
}

/// The pieces of the chunks `mine` (a contiguous range of chunk indices) of a tree over
/// `total` chunks, with `chunk` giving the sum of each of them: the largest tree nodes inside
/// `mine`, and single chunks of the leaves `mine` cuts; in chunk order.
pub fn pieces<const K: usize>(
    total: usize,
    mine: Range<usize>,
    chunk: &mut dyn FnMut(usize) -> [f64; K],
) -> Vec<TreePiece<K>> {
    fn walk<const K: usize>(
        a: usize,
        b: usize,
        mine: &Range<usize>,
        chunk: &mut dyn FnMut(usize) -> [f64; K],
        out: &mut Vec<TreePiece<K>>,
    ) {
        if b <= mine.start || a >= mine.end || a == b {
            return;
        }
        if mine.start <= a && b <= mine.end {
            out.push(TreePiece {
                chunks: a as u32..b as u32,
                sum: node(a, b, chunk),
            });
        } else if b - a <= LEAF_CHUNKS {
            for c in a.max(mine.start)..b.min(mine.end) {
                out.push(TreePiece {
                    chunks: c as u32..c as u32 + 1,
                    sum: chunk(c),
                });
            }
        } else {
            let m = a + (b - a) / 2;
            walk(a, m, mine, chunk, out);
            walk(m, b, mine, chunk, out);
        }
    }
    let mut out = Vec::new();
    walk(0, total, &mine, chunk, &mut out);
    out
}

/// The tree's sum over `total` chunks from the pieces of every rank (any order; together
/// they cover every chunk once). Panics if a chunk is missing.
pub fn from_pieces<const K: usize>(total: usize, pieces: &[TreePiece<K>]) -> [f64; K] {
    let mut sorted: Vec<&TreePiece<K>> = pieces.iter().collect();
    sorted.sort_by_key(|p| p.chunks.start);
    let find = |a: usize| {
        sorted
            .binary_search_by_key(&(a as u32), |p| p.chunks.start)
            .ok()
            .map(|k| sorted[k])
    };
    fn eval<'p, const K: usize>(
        a: usize,
        b: usize,
        find: &dyn Fn(usize) -> Option<&'p TreePiece<K>>,
    ) -> [f64; K] {
        if let Some(p) = find(a).filter(|p| p.chunks.end as usize == b) {
            return p.sum;
        }
        if b - a <= LEAF_CHUNKS {
            // A leaf cut between ranks: its chunks one by one, in the leaf's own order.
            return node(a, b, &mut |c| {
                find(c)
                    .filter(|p| p.chunks.end as usize == c + 1)
                    .unwrap_or_else(|| panic!("no piece for chunk {c}"))
                    .sum
            });
        }
        let m = a + (b - a) / 2;
        let l = eval(a, m, find);
        let r = eval(m, b, find);
        std::array::from_fn(|s| l[s] + r[s])
    }
    if total == 0 {
        return [0.0; K];
    }
    eval(0, total, &find)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explicit::chunk_tree;

    /// Terms of very different sizes, so that any other order changes the bits.
    fn terms(n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|k| {
                let x = k as f64;
                [
                    (0.37 * x).sin() * 10f64.powi((k % 17) as i32 - 8),
                    (0.11 * x).cos() * 1e-3,
                ]
            })
            .collect()
    }

    /// One chunk's sums in four lanes, as the passes add them.
    fn chunk_sum(t: &[[f64; 2]], r: Range<usize>) -> [f64; 2] {
        let mut w = [[0.0; 2]; 4];
        for k in r.clone() {
            for s in 0..2 {
                w[(k - r.start) % 4][s] += t[k][s];
            }
        }
        [0, 1].map(|s| (w[0][s] + w[1][s]) + (w[2][s] + w[3][s]))
    }

    #[test]
    fn pieces_of_any_contiguous_dof_ranges_give_the_one_process_bits() {
        for &n in &[
            1usize,
            511,
            512,
            513,
            8 * 512 + 7,
            10_000,
            100_003,
            1_000_000,
        ] {
            let t = terms(n);
            let whole = chunk_tree(n, &|r| chunk_sum(&t, r));
            let total = n_chunks(n);
            for ranks in [1usize, 2, 3, 7, 64] {
                // Uneven DOF ranges (some shorter than a chunk, some empty).
                let mut cuts: Vec<usize> = (1..ranks)
                    .map(|r| {
                        (n as u64 * (r as u64 * r as u64) / (ranks as u64 * ranks as u64)) as usize
                    })
                    .collect();
                cuts.insert(0, 0);
                cuts.push(n);
                let mut all = Vec::new();
                let mut covered = 0;
                for w in cuts.windows(2) {
                    let mine = chunks_starting_in(w[0]..w[1], n);
                    covered += mine.len();
                    // The rank sums whole chunks (the later ranks' terms of its last chunk
                    // received).
                    all.extend(pieces(total, mine, &mut |c| {
                        chunk_sum(&t, c * DOF_CHUNK..((c + 1) * DOF_CHUNK).min(n))
                    }));
                }
                assert_eq!(covered, total, "n {n}, {ranks} ranks: every chunk once");
                let got = from_pieces(total, &all);
                assert_eq!(
                    got.map(f64::to_bits),
                    whole.map(f64::to_bits),
                    "n {n}, {ranks} ranks"
                );
                // Few values per rank: O(log n) nodes plus the chunks of two cut leaves.
                assert!(all.len() <= ranks * (2 * 20 + 2 * LEAF_CHUNKS));
            }
            // The tree's order matters here: one sequential sum differs.
            if n > 2 * DOF_CHUNK * LEAF_CHUNKS {
                let seq: f64 = t.iter().map(|x| x[0]).sum();
                assert_ne!(seq.to_bits(), whole[0].to_bits(), "n {n}");
            }
        }
    }

    #[test]
    #[should_panic(expected = "no piece for chunk 3")]
    fn a_missing_chunk_is_an_error() {
        let t = terms(10 * 512);
        let mut p = pieces(10, 0..3, &mut |c| chunk_sum(&t, c * 512..(c + 1) * 512));
        p.extend(pieces(10, 4..10, &mut |c| {
            chunk_sum(&t, c * 512..(c + 1) * 512)
        }));
        from_pieces(10, &p);
    }
}
