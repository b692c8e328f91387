//! Rebalancing a distributed run by measured chunk costs (issue 14).
//!
//! The partition ([`super::partition`]) balances facets × evaluations, but a facet's cost
//! depends on its state (DamageLattice takes a shortcut for a facet inside its elastic limit)
//! and on its law (Polymer against Elastic: 64–67 % imbalance measured on a box half of each),
//! and every exchange waits for the slowest rank. A rank's exchange therefore times every chunk
//! it evaluates, keeping each chunk's shortest evaluation since the last decision
//! ([`Owners::add_time`]: robust to the moments the operating system takes the core away,
//! which lengthen single evaluations). Every [`Rebalance::every`] macro steps
//! ([`Owners::macro_step`], counted between macro steps by the run loop) the ranks share their
//! chunks' times in the next force exchange they make anyway, and every rank computes the
//! same new owners from the same numbers ([`Owners::decide`]: recursive bisection of the
//! level's chunks along the Morton curve weighted by their measured times, taken only when the
//! imbalance was measured at two decisions in a row and the new cut lowers it by a margin). Between the next two macro steps
//! ([`crate::model::Domain::between_macro_steps`]) the domain moves the material history and
//! tractions of the chunks that change hands from their old owners to the new ones (a
//! collective, [`super::ChunkExchange::send_chunks`]) and switches
//! ([`super::ChunkExchange::commit_moves`]); the force evaluations before that run on the old
//! owners.
//!
//! A chunk's results do not depend on which rank computes it, so the bits of the run stay those
//! of one process whatever the owners, the timings or the moves. The snapshot pieces stay those
//! of the first partition ([`Owners::in_piece`]): before a snapshot a rank gets the state of its
//! piece's chunks that others now own ([`Owners::piece_moves`]).

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Mutex;

/// When and how a distributed run rebalances its chunks (a plain struct of parameters).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rebalance {
    /// Macro steps between two decisions (0: never rebalance, the owners of the first
    /// partition throughout).
    pub every: u64,
    /// Measured imbalance [-] (the slowest rank's chunk time over the mean, minus 1) above
    /// which the chunks are re-cut; the new cut is taken only if it lowers the measured
    /// imbalance by at least half of this.
    pub threshold: f64,
    /// What moving a chunk to another rank costs, in evaluations of that chunk [-]: a new cut
    /// is taken only if the time it saves over the rest of the run (the slowest rank's
    /// measured time per force evaluation, before and after, times the evaluations left)
    /// exceeds the cost of its moves on the rank that moves the most. Measured on the
    /// 10⁵-particle LDPM box of the MPI benchmark: 0.7–1 µs per DamageLattice facet moved
    /// (state and facets) against about 35 ns per evaluation, 20–30 evaluations.
    pub move_cost: f64,
    /// Testing: ignore the times and give every chunk to the next rank at every decision
    /// (every chunk moves: the migration's worst case).
    #[doc(hidden)]
    pub rotate: bool,
}

impl Default for Rebalance {
    fn default() -> Self {
        Rebalance {
            every: 0,
            threshold: 0.05,
            move_cost: 30.0,
            rotate: false,
        }
    }
}

/// One chunk that changes hands: its state goes from rank `from` to rank `to`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChunkMove {
    /// The chunk (domain chunk order).
    pub chunk: u32,
    /// The rank that holds its current state.
    pub from: u32,
    /// The rank that needs it.
    pub to: u32,
}

/// What rebalancing did on one rank's domain so far.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RebalanceStats {
    /// Decisions made (times shared).
    pub decisions: u64,
    /// New cuts taken.
    pub rebalances: u64,
    /// Chunks moved in them.
    pub chunks_moved: u64,
    /// The measured imbalance [-] of the owners at the last decision (the slowest rank's
    /// chunk times over the mean, minus 1).
    pub last_imbalance: f64,
    /// The largest measured imbalance [-] at a decision.
    pub max_imbalance: f64,
    /// Wall time this rank spent moving chunks [s]: sending their state (and facets) and
    /// rebuilding its stored facets ([`crate::model::Domain::between_macro_steps`]).
    pub move_seconds: f64,
}

/// The chunk owners of one domain on one rank of a distributed run, which rebalancing may
/// change: safe to read from the force kernels' threads ([`Owners::owns`] is an atomic load),
/// changed only between force evaluations.
pub struct Owners {
    /// This rank.
    rank: u32,
    /// Ranks of the run.
    ranks: usize,
    /// Per chunk: its current owner.
    owner: Vec<AtomicU32>,
    /// Per chunk: the owner of the first partition, whose rank writes it in the snapshots.
    piece: Vec<u32>,
    /// The chunks along the Morton curve (the order the bisection cuts).
    order: Vec<u32>,
    /// Per chunk: its shortest evaluation on this rank since the last decision [ns]
    /// (`u64::MAX`: none).
    nanos: Vec<AtomicU64>,
    /// The parameters.
    params: Rebalance,
    /// Macro steps so far ([`Owners::macro_step`]).
    steps: AtomicU64,
    /// Whether the next force exchange carries the chunk times for a decision.
    armed: AtomicBool,
    /// Whether the last decision measured an imbalance above the threshold.
    over: AtomicBool,
    /// Whether `pending` holds owners not yet committed.
    has_pending: AtomicBool,
    /// Force exchanges so far ([`Owners::due`] is asked at every one).
    exchanges: AtomicU64,
    /// Macro steps and exchanges at the last decision.
    at_decision: Mutex<(u64, u64)>,
    /// Macro steps left in the run ([`Owners::set_steps_left`]; `u64::MAX`: not known, and
    /// every cut that lowers the imbalance enough pays off).
    steps_left: AtomicU64,
    /// The owners decided and not yet committed.
    pending: Mutex<Option<Vec<u32>>>,
    /// What was done.
    stats: Mutex<RebalanceStats>,
}

impl Owners {
    /// The owners `owners` (per chunk, a rank below `ranks`) of `rank`'s domain, its chunks
    /// along the Morton curve `order` (a permutation of the chunks), rebalanced by `params`.
    pub fn new(
        rank: u32,
        ranks: usize,
        owners: &[u32],
        order: Vec<u32>,
        params: Rebalance,
    ) -> Self {
        assert_eq!(
            order.len(),
            owners.len(),
            "one place in the order per chunk"
        );
        Owners {
            rank,
            ranks,
            owner: owners.iter().map(|&o| AtomicU32::new(o)).collect(),
            piece: owners.to_vec(),
            order,
            nanos: owners.iter().map(|_| AtomicU64::new(u64::MAX)).collect(),
            params,
            steps: AtomicU64::new(0),
            armed: AtomicBool::new(false),
            over: AtomicBool::new(false),
            has_pending: AtomicBool::new(false),
            exchanges: AtomicU64::new(0),
            at_decision: Mutex::new((0, 0)),
            steps_left: AtomicU64::new(u64::MAX),
            pending: Mutex::new(None),
            stats: Mutex::new(RebalanceStats::default()),
        }
    }

    /// Number of chunks.
    pub fn len(&self) -> usize {
        self.owner.len()
    }

    /// Whether the domain has no chunk.
    pub fn is_empty(&self) -> bool {
        self.owner.is_empty()
    }

    /// This rank.
    pub fn rank(&self) -> u32 {
        self.rank
    }

    /// The current owner of chunk `c`.
    pub fn owner(&self, c: usize) -> u32 {
        self.owner[c].load(Ordering::Relaxed)
    }

    /// Whether this rank currently evaluates chunk `c`.
    pub fn owns(&self, c: usize) -> bool {
        self.owner(c) == self.rank
    }

    /// Every chunk's current owner.
    pub fn current(&self) -> Vec<u32> {
        (0..self.len()).map(|c| self.owner(c)).collect()
    }

    /// Whether chunk `c` is in this rank's snapshot pieces (the first partition's owner).
    pub fn in_piece(&self, c: usize) -> bool {
        self.piece[c] == self.rank
    }

    /// The rank whose snapshot pieces hold chunk `c` (its owner in the first partition).
    pub fn piece_rank(&self, c: usize) -> u32 {
        self.piece[c]
    }

    /// Whether the chunks are timed (rebalancing is on).
    pub fn timing(&self) -> bool {
        self.params.every > 0
    }

    /// Chunk `c`'s evaluation on this rank took `nanos` [ns]: its time is the shortest
    /// since the last decision (a chunk's cost is the same evaluation after evaluation but for
    /// its facets' state; a longer one was interrupted).
    pub fn add_time(&self, c: usize, nanos: u64) {
        self.nanos[c].fetch_min(nanos, Ordering::Relaxed);
    }

    /// Called between two macro steps (on every rank alike): every [`Rebalance::every`] of
    /// them, the next force exchange carries the chunk times for a decision.
    pub fn macro_step(&self) {
        let n = self.steps.fetch_add(1, Ordering::Relaxed) + 1;
        if self.params.every > 0 && n.is_multiple_of(self.params.every) {
            self.armed.store(true, Ordering::Relaxed);
        }
    }

    /// Called at every force exchange (on every rank alike): whether this one carries the
    /// chunk times for a decision (the first after every [`Rebalance::every`] macro steps).
    pub fn due(&self) -> bool {
        self.exchanges.fetch_add(1, Ordering::Relaxed);
        self.armed.swap(false, Ordering::Relaxed)
    }

    /// Tell the owners how many macro steps the run has left (the run loop, between macro
    /// steps, on every rank alike): what a new cut may save is counted over them.
    pub fn set_steps_left(&self, macro_steps: u64) {
        self.steps_left.store(macro_steps, Ordering::Relaxed);
    }

    /// Whether owners `new` save more time than moving to them from `current` costs, by the
    /// chunk times `nanos` of one evaluation: the slowest rank's time falls by ΔT per force
    /// evaluation, over the evaluations left (the macro steps left times the exchanges per
    /// macro step since the last decision), against [`Rebalance::move_cost`] evaluations of
    /// every chunk that leaves or reaches the rank that moves the most. Always when the steps
    /// left are not known.
    fn pays_off(&self, current: &[u32], new: &[u32], nanos: &[u64]) -> bool {
        let left = self.steps_left.load(Ordering::Relaxed);
        if left == u64::MAX {
            return true;
        }
        let slowest = |owner: &[u32]| {
            let mut t = vec![0u128; self.ranks];
            for (&o, &n) in owner.iter().zip(nanos) {
                t[o as usize] += u128::from(n);
            }
            t.into_iter().max().unwrap_or(0)
        };
        let gain = slowest(current).saturating_sub(slowest(new)) as f64;
        let (steps, exchanges) = (
            self.steps.load(Ordering::Relaxed),
            self.exchanges.load(Ordering::Relaxed),
        );
        let (s0, x0) = *self.at_decision.lock().unwrap_or_else(|e| e.into_inner());
        let per_step = if steps > s0 {
            exchanges.saturating_sub(x0) as f64 / (steps - s0) as f64
        } else {
            1.0
        };
        let mut moving = vec![0u128; self.ranks];
        for m in moves(current, new) {
            let n = u128::from(nanos[m.chunk as usize]);
            moving[m.from as usize] += n;
            moving[m.to as usize] += n;
        }
        let cost = self.params.move_cost * moving.into_iter().max().unwrap_or(0) as f64;
        gain * left as f64 * per_step > cost
    }

    /// The times [ns] of this rank's chunks (ascending chunks): each one's shortest
    /// evaluation since the last decision (0 if it was not evaluated), which are reset.
    pub fn take_times(&self) -> Vec<u64> {
        (0..self.len())
            .filter(|&c| self.owns(c))
            .map(|c| match self.nanos[c].swap(u64::MAX, Ordering::Relaxed) {
                u64::MAX => 0,
                n => n,
            })
            .collect()
    }

    /// Decide from every chunk's time `nanos` (chunk order; the same numbers on every rank,
    /// so the same decision): the chunks re-cut by recursive bisection of the Morton order
    /// weighted by their times, kept as pending if the current imbalance is above the
    /// threshold at this decision and at the one before, and the new cut lowers it by at least
    /// half the threshold.
    pub fn decide(&self, nanos: &[u64]) {
        assert_eq!(nanos.len(), self.len(), "a time per chunk");
        let current = self.current();
        let now = imbalance(&current, nanos, self.ranks);
        // LDPM_REBALANCE_TRACE=1: where the measured time is (rank 0 prints it; README,
        // "Distributed runs").
        if self.rank == 0 && std::env::var_os("LDPM_REBALANCE_TRACE").is_some_and(|v| v == "1") {
            let mut t = vec![0u64; self.ranks];
            for (&o, &n) in current.iter().zip(nanos) {
                t[o as usize] += n;
            }
            let k = self.order.len();
            let ms = |n: u64| format!("{:.3}", n as f64 / 1e6);
            let tenths: Vec<String> = (0..10)
                .map(|d| {
                    ms(self.order[d * k / 10..(d + 1) * k / 10]
                        .iter()
                        .map(|&c| nanos[c as usize])
                        .sum())
                })
                .collect();
            let per_rank: Vec<String> = t.iter().map(|&n| ms(n)).collect();
            eprintln!(
                "rebalance: chunk time since the last decision per rank [{}] ms, per tenth of the chunks along the Morton order [{}] ms",
                per_rank.join(", "),
                tenths.join(", ")
            );
        }
        let new = if self.params.rotate {
            current
                .iter()
                .map(|&o| (o + 1) % self.ranks as u32)
                .collect()
        } else {
            let w: Vec<u64> = self
                .order
                .iter()
                .map(|&c| nanos[c as usize].max(1))
                .collect();
            let mut by_order = vec![0u32; w.len()];
            super::quality::bisect_weights(&w, 0, self.ranks, &mut by_order);
            let mut new = vec![0u32; w.len()];
            for (&c, &o) in self.order.iter().zip(&by_order) {
                new[c as usize] = o;
            }
            let then = imbalance(&new, nanos, self.ranks);
            // A window of imbalance alone may be another process taking a core for a while:
            // only an imbalance measured at two decisions in a row re-cuts.
            let over = now > self.params.threshold;
            let before = self.over.swap(over, Ordering::Relaxed);
            if !over
                || !before
                || then > now - 0.5 * self.params.threshold
                || !self.pays_off(&current, &new, nanos)
            {
                new.clone_from(&current);
            }
            new
        };
        *self.at_decision.lock().unwrap_or_else(|e| e.into_inner()) = (
            self.steps.load(Ordering::Relaxed),
            self.exchanges.load(Ordering::Relaxed),
        );
        {
            let mut s = self.stats.lock().unwrap_or_else(|e| e.into_inner());
            s.decisions += 1;
            s.last_imbalance = now;
            s.max_imbalance = s.max_imbalance.max(now);
        }
        // A decision replaces an earlier one not yet committed (and a kept cut cancels it).
        let mut pending = self.pending.lock().unwrap_or_else(|e| e.into_inner());
        *pending = (new != current).then_some(new);
        self.has_pending.store(pending.is_some(), Ordering::Release);
    }

    /// Whether owners were decided and not yet committed (one atomic load).
    pub fn has_pending(&self) -> bool {
        self.has_pending.load(Ordering::Acquire)
    }

    /// The moves from the current owners to the pending ones (empty if none is pending).
    pub fn pending_moves(&self) -> Vec<ChunkMove> {
        let pending = self.pending.lock().unwrap_or_else(|e| e.into_inner());
        match &*pending {
            Some(new) => moves(&self.current(), new),
            None => Vec::new(),
        }
    }

    /// Switch to the pending owners (after their state has moved); returns the new owners, or
    /// `None` if none was pending.
    pub fn commit(&self) -> Option<Vec<u32>> {
        let new = self
            .pending
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take()?;
        let moved = moves(&self.current(), &new).len() as u64;
        for (o, &n) in self.owner.iter().zip(&new) {
            o.store(n, Ordering::Relaxed);
        }
        // Times a rank took of chunks it gives away would otherwise wait for their return;
        // and the new cut is measured for two windows before the next.
        for t in &self.nanos {
            t.store(u64::MAX, Ordering::Relaxed);
        }
        self.over.store(false, Ordering::Relaxed);
        self.has_pending.store(false, Ordering::Release);
        let mut s = self.stats.lock().unwrap_or_else(|e| e.into_inner());
        s.rebalances += 1;
        s.chunks_moved += moved;
        Some(new)
    }

    /// The moves that bring every snapshot piece's chunks their current state: from each
    /// chunk's current owner to its piece's rank, where they differ (the same list on every
    /// rank).
    pub fn piece_moves(&self) -> Vec<ChunkMove> {
        moves(&self.current(), &self.piece)
    }

    /// Count `seconds` [s] of wall time spent moving chunks ([`RebalanceStats::move_seconds`]).
    pub fn add_move_time(&self, seconds: f64) {
        self.stats
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .move_seconds += seconds;
    }

    /// What was done so far.
    pub fn stats(&self) -> RebalanceStats {
        *self.stats.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The chunks whose owner differs between `from` and `to`, ascending.
pub fn moves(from: &[u32], to: &[u32]) -> Vec<ChunkMove> {
    from.iter()
        .zip(to)
        .enumerate()
        .filter(|(_, (a, b))| a != b)
        .map(|(c, (&from, &to))| ChunkMove {
            chunk: c as u32,
            from,
            to,
        })
        .collect()
}

/// Imbalance of the owners `owner` under the chunk times `nanos`: the largest rank's time
/// over the mean, minus 1 (0 when nothing was timed).
pub fn imbalance(owner: &[u32], nanos: &[u64], ranks: usize) -> f64 {
    let mut t = vec![0u128; ranks];
    for (&o, &n) in owner.iter().zip(nanos) {
        t[o as usize] += u128::from(n);
    }
    max_over_mean(&t)
}

/// The largest of the ranks' `work` over their mean, minus 1 (0 when there is none): the
/// imbalance of a partition ([`super::Decomposition::imbalance`]) and of measured times.
pub(crate) fn max_over_mean(work: &[u128]) -> f64 {
    let total: u128 = work.iter().sum();
    if total == 0 {
        return 0.0;
    }
    let max = *work.iter().max().unwrap_or(&0) as f64;
    max * work.len() as f64 / total as f64 - 1.0
}

/// The chunks of `level` along the Morton curve of their facets' mean centroids (ties by
/// chunk): the order [`Owners`] re-cuts.
pub fn chunk_order(level: &super::LevelView<'_>) -> Vec<u32> {
    let cube = crate::model::assembly::MortonCube::around(
        (0..level.facets.len()).map(|k| level.centroid(k)),
    );
    let mut keyed: Vec<(u64, u32)> = level
        .chunk_facets()
        .iter()
        .enumerate()
        .map(|(c, r)| {
            let n = r.len().max(1) as f64;
            let mean = r
                .clone()
                .fold(glam::DVec3::ZERO, |s, k| s + level.centroid(k))
                / n;
            (cube.key(mean), c as u32)
        })
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, c)| c).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn owners(initial: &[u32], ranks: usize, params: Rebalance) -> Owners {
        Owners::new(
            0,
            ranks,
            initial,
            (0..initial.len() as u32).collect(),
            params,
        )
    }

    const ON: Rebalance = Rebalance {
        every: 2,
        threshold: 0.05,
        move_cost: 30.0,
        rotate: false,
    };

    #[test]
    fn a_cut_that_saves_less_than_its_moves_cost_is_kept() {
        // As below: the cut takes the slowest rank from 120 to 90 per evaluation and moves
        // chunk 4 (30 per evaluation) from rank 1 to rank 0: 30 × 30 = 900 to move.
        let o = owners(&[0, 0, 0, 0, 1, 1, 1, 1], 2, ON);
        let t = [10, 10, 10, 10, 30, 30, 30, 30];
        // Macro steps of two force exchanges each.
        let steps = |n: usize| {
            for _ in 0..n {
                o.macro_step();
                o.due();
                o.due();
            }
        };
        steps(2);
        o.set_steps_left(15);
        o.decide(&t);
        steps(2);
        o.decide(&t);
        assert!(
            !o.has_pending(),
            "15 steps left x 2 evaluations x 30 saved = 900, not more than 900: kept"
        );
        steps(2);
        o.set_steps_left(16);
        o.decide(&t);
        assert!(o.has_pending(), "16 x 2 x 30 = 960 saved: taken");
        // Not known: every cut that lowers the imbalance enough.
        let o = owners(&[0, 0, 0, 0, 1, 1, 1, 1], 2, ON);
        o.set_steps_left(u64::MAX);
        o.decide(&t);
        o.decide(&t);
        assert!(o.has_pending());
    }

    #[test]
    fn a_slow_half_gives_chunks_to_the_fast_half() {
        // Chunks 0..4 on rank 0, 4..8 on rank 1; rank 1's chunks take three times as long.
        let o = owners(&[0, 0, 0, 0, 1, 1, 1, 1], 2, ON);
        let t = [10, 10, 10, 10, 30, 30, 30, 30];
        assert!((imbalance(&o.current(), &t, 2) - 0.5).abs() < 1e-12);
        o.decide(&t);
        assert!(!o.has_pending(), "one window of imbalance is not enough");
        o.decide(&t);
        assert!(o.has_pending(), "the second in a row re-cuts");
        let m = o.pending_moves();
        assert_eq!(
            m,
            [ChunkMove {
                chunk: 4,
                from: 1,
                to: 0
            }],
            "one chunk moves to rank 0: 70 against 90 instead of 40 against 120"
        );
        assert_eq!(o.commit(), Some(vec![0, 0, 0, 0, 0, 1, 1, 1]));
        assert!(!o.has_pending() && o.commit().is_none());
        assert!(
            o.owns(4) && !o.in_piece(4),
            "owned now, still rank 1's piece"
        );
        assert_eq!(
            o.piece_moves(),
            [ChunkMove {
                chunk: 4,
                from: 0,
                to: 1
            }]
        );
        assert_eq!(
            o.stats(),
            RebalanceStats {
                decisions: 2,
                rebalances: 1,
                chunks_moved: 1,
                last_imbalance: 0.5,
                max_imbalance: 0.5,
                move_seconds: 0.0,
            }
        );
    }

    #[test]
    fn a_balanced_or_unimprovable_cut_is_kept() {
        let o = owners(&[0, 0, 1, 1], 2, ON);
        o.decide(&[10, 11, 10, 10]);
        o.decide(&[10, 11, 10, 10]);
        assert!(
            !o.has_pending(),
            "2.4 % imbalance is under the 5 % threshold"
        );
        // One heavy chunk: no cut does better than it.
        let o = owners(&[0, 1, 1, 1], 2, ON);
        o.decide(&[100, 1, 1, 1]);
        o.decide(&[100, 1, 1, 1]);
        assert!(!o.has_pending(), "the heavy chunk alone is the best cut");
        assert_eq!(o.stats().decisions, 2);
        // An imbalance between balanced windows: not two in a row.
        let o = owners(&[0, 0, 1, 1], 2, ON);
        for t in [[10, 10, 30, 30], [10, 10, 10, 10], [10, 10, 30, 30]] {
            o.decide(&t);
            assert!(!o.has_pending(), "{t:?}");
        }
    }

    #[test]
    fn the_cut_follows_the_morton_order_not_the_chunk_numbers() {
        // Chunks in the order 3, 2, 1, 0 along the curve: rank 0 gets a prefix of that order.
        let o = Owners::new(1, 2, &[1, 1, 0, 0], vec![3, 2, 1, 0], ON);
        o.decide(&[30, 30, 10, 10]);
        o.decide(&[30, 30, 10, 10]);
        assert_eq!(o.commit(), Some(vec![1, 0, 0, 0]));
        assert!(o.owns(0) && !o.owns(1));
    }

    #[test]
    fn decisions_come_every_given_exchanges_and_times_are_reset() {
        let o = owners(&[0, 0, 1], 2, ON);
        let due: Vec<bool> = (0..6)
            .map(|_| {
                o.macro_step();
                // Two force exchanges in every macro step: only the first carries the times.
                let first = o.due();
                assert!(!o.due());
                first
            })
            .collect();
        assert_eq!(due, [false, true, false, true, false, true]);
        o.add_time(0, 5);
        o.add_time(1, 7);
        o.add_time(0, 3);
        o.add_time(0, 9);
        assert_eq!(
            o.take_times(),
            [3, 7],
            "rank 0's chunks 0 and 1: their shortest"
        );
        assert_eq!(o.take_times(), [0, 0]);
        let off = owners(&[0, 1], 2, Rebalance::default());
        assert!(
            !off.timing()
                && !(0..10).any(|_| {
                    off.macro_step();
                    off.due()
                }),
            "every: 0 never decides"
        );
    }

    #[test]
    fn rotation_moves_every_chunk_to_the_next_rank() {
        let o = owners(&[0, 1, 2, 2], 3, Rebalance { rotate: true, ..ON });
        o.decide(&[0; 4]);
        assert_eq!(o.pending_moves().len(), 4);
        assert_eq!(o.commit(), Some(vec![1, 2, 0, 0]));
    }
}
