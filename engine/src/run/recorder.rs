//! The history: one row per recorded step — the energy ledger, the integrator's own columns
//! and the monitors — to `history.csv` and/or kept in memory, with the running statistics of
//! every monitor.

use super::health::{stored, Totals};
use super::summary::{History, MonitorStats};
use crate::checkpoint::{CheckpointError, Reader, Writer};
use crate::integrator::{Part, Stepper};
use crate::output::CsvWriter;
use crate::scenario::{MonitorKind, ResolvedMonitor};

use super::summary::LEDGER_COLUMNS as ENERGY_COLUMNS;

/// Where a monitor reads its values: (part, flat DOF index) pairs.
struct MonitorTap {
    kind: MonitorKind,
    taps: Vec<(usize, usize)>,
    count: f64,
    /// Taps of the `Strain` reference set, whose mean is subtracted.
    minus: Vec<(usize, usize)>,
    minus_count: f64,
    scale: f64,
}

/// The (part, flat DOF) pairs of `particles`' DOF `dof`: every copy of a particle (one per
/// part holding it) when `all_copies` (reactions sum over
/// them), else the first.
fn taps_of(
    parts: &[Part<'_>],
    ndof: usize,
    particles: &[u32],
    dof: u8,
    all_copies: bool,
) -> Vec<(usize, usize)> {
    let mut t = Vec::new();
    for &p in particles {
        for (pi, part) in parts.iter().enumerate() {
            if let Some(lp) = part.domain.local_particle(p) {
                t.push((pi, lp * ndof + dof as usize));
                if !all_copies {
                    break;
                }
            }
        }
    }
    t
}

impl MonitorTap {
    /// The (part, DOF) pairs it reads.
    fn reads(&self) -> impl Iterator<Item = &(usize, usize)> {
        self.taps.iter().chain(&self.minus)
    }

    fn new(parts: &[Part<'_>], ndof: usize, m: &ResolvedMonitor) -> Self {
        let sum = matches!(m.kind, MonitorKind::Reaction | MonitorKind::Stress);
        MonitorTap {
            kind: m.kind,
            taps: taps_of(parts, ndof, &m.particles, m.dof, sum),
            count: m.particles.len() as f64,
            minus: taps_of(parts, ndof, &m.reference, m.dof, false),
            minus_count: m.reference.len() as f64,
            scale: m.scale,
        }
    }

    fn sum(&self, parts: &[Part<'_>], taps: &[(usize, usize)]) -> f64 {
        taps.iter()
            .map(|&(p, d)| {
                let st = parts[p].state;
                match self.kind {
                    MonitorKind::Reaction | MonitorKind::Stress => st.reaction[d],
                    MonitorKind::Displacement | MonitorKind::Strain => st.u[d],
                    MonitorKind::Velocity => st.v[d],
                }
            })
            .sum()
    }

    fn read(&self, parts: &[Part<'_>]) -> f64 {
        let s = self.sum(parts, &self.taps);
        match self.kind {
            MonitorKind::Reaction => s,
            MonitorKind::Displacement | MonitorKind::Velocity => s / self.count,
            MonitorKind::Stress => s * self.scale,
            MonitorKind::Strain => {
                (s / self.count - self.sum(parts, &self.minus) / self.minus_count) * self.scale
            }
        }
    }
}

/// The history being recorded.
pub(crate) struct Recorder {
    /// Column names.
    pub columns: Vec<String>,
    /// Monitor names, in column order.
    names: Vec<String>,
    /// Where each monitor reads its values.
    taps: Vec<MonitorTap>,
    /// The CSV history file, if written.
    pub csv: Option<CsvWriter>,
    /// The rows kept in memory (`RunOptions::keep_history`).
    pub kept: Option<History>,
    /// Max, min, last value and time of the largest magnitude of every monitor.
    stats: Vec<MonitorStats>,
    /// Largest magnitude of every monitor so far.
    peak_abs: Vec<f64>,
    /// One row, reused: recording allocates nothing (only `keep_history` copies rows).
    row: Vec<f64>,
    /// Rows recorded so far (also those of the run a restart continues).
    pub rows: u64,
    /// Wall time of the recording [s]: the stored energy (ledger), the monitors, the CSV row.
    pub seconds: [f64; 3],
}

impl Recorder {
    /// Per part of `n_parts`: the DOFs the monitors read, ascending (what an owner-computes
    /// run gathers before a row, [`crate::integrator::Stepper::gather_state`]).
    pub fn tapped_dofs(&self, n_parts: usize) -> Vec<Vec<u32>> {
        let mut out = vec![Vec::new(); n_parts];
        for &(p, d) in self.taps.iter().flat_map(MonitorTap::reads) {
            out[p].push(d as u32);
        }
        for v in &mut out {
            v.sort_unstable();
            v.dedup();
        }
        out
    }

    /// A recorder of the ledger, `stepper`'s own columns and `monitors`; `keep` keeps the rows
    /// in memory.
    pub fn new(
        stepper: &dyn Stepper,
        ndof: usize,
        monitors: &[ResolvedMonitor],
        keep: bool,
    ) -> Self {
        let parts = stepper.parts();
        let taps: Vec<MonitorTap> = monitors
            .iter()
            .map(|m| MonitorTap::new(&parts, ndof, m))
            .collect();
        let names: Vec<String> = monitors.iter().map(|m| m.name.clone()).collect();
        let columns: Vec<String> = ENERGY_COLUMNS
            .iter()
            .chain(stepper.columns())
            .map(|s| s.to_string())
            .chain(names.iter().cloned())
            .collect();
        let n = taps.len();
        Recorder {
            kept: keep.then(|| History {
                columns: columns.clone(),
                rows: Vec::new(),
            }),
            row: Vec::with_capacity(columns.len()),
            columns,
            names,
            taps,
            csv: None,
            seconds: [0.0; 3],
            stats: vec![
                MonitorStats {
                    max: f64::NEG_INFINITY,
                    min: f64::INFINITY,
                    last: 0.0,
                    t_peak: 0.0
                };
                n
            ],
            peak_abs: vec![0.0; n],
            rows: 0,
        }
    }

    /// Write the row count and the monitor statistics to a checkpoint.
    pub fn save(&self, w: &mut Writer) {
        w.u64(self.rows);
        w.u64(self.stats.len() as u64);
        for (s, p) in self.stats.iter().zip(&self.peak_abs) {
            for x in [s.max, s.min, s.last, s.t_peak, *p] {
                w.f64(x);
            }
        }
    }

    /// Read what [`Recorder::save`] wrote; the row count.
    pub fn restore(&mut self, r: &mut Reader<'_>) -> Result<u64, CheckpointError> {
        self.rows = r.u64("the history row count")?;
        let n = r.u64("the monitor statistics")?;
        if n != self.stats.len() as u64 {
            return Err(CheckpointError::Mismatch(format!(
                "{n} monitors saved, {} here",
                self.stats.len()
            )));
        }
        for (s, p) in self.stats.iter_mut().zip(&mut self.peak_abs) {
            s.max = r.f64("the monitor statistics")?;
            s.min = r.f64("the monitor statistics")?;
            s.last = r.f64("the monitor statistics")?;
            s.t_peak = r.f64("the monitor statistics")?;
            *p = r.f64("the monitor statistics")?;
        }
        Ok(self.rows)
    }

    /// Record the state after macro step `step` (time `t`), whose ledger totals are `tt` and
    /// energy balance error `err`.
    pub fn record(
        &mut self,
        step: u64,
        t: f64,
        stepper: &dyn Stepper,
        tt: &Totals,
        err: f64,
    ) -> Result<(), String> {
        let parts = stepper.parts();
        let row = &mut self.row;
        row.clear();
        let clock = std::time::Instant::now();
        let es = stored(&parts);
        self.seconds[0] += clock.elapsed().as_secs_f64();
        let clock = std::time::Instant::now();
        row.extend([
            t,
            step as f64,
            tt.kinetic,
            tt.w_int,
            es,
            tt.w_int - es,
            tt.w_ext,
            tt.w_damp,
            tt.w_iface,
            err,
        ]);
        stepper.record(row);
        for (k, tap) in self.taps.iter().enumerate() {
            let v = tap.read(&parts);
            let s = &mut self.stats[k];
            s.max = s.max.max(v);
            s.min = s.min.min(v);
            s.last = v;
            if v.abs() > self.peak_abs[k] {
                self.peak_abs[k] = v.abs();
                s.t_peak = t;
            }
            row.push(v);
        }
        self.seconds[1] += clock.elapsed().as_secs_f64();
        let clock = std::time::Instant::now();
        if let Some(w) = &mut self.csv {
            w.row(row)?;
        }
        self.seconds[2] += clock.elapsed().as_secs_f64();
        if let Some(h) = &mut self.kept {
            h.rows.push(row.clone());
        }
        self.rows += 1;
        Ok(())
    }

    /// The statistics of every monitor that recorded a finite value, by name.
    pub fn monitor_stats(&self) -> impl Iterator<Item = (&String, MonitorStats)> + '_ {
        self.names
            .iter()
            .zip(&self.stats)
            .filter(|(_, s)| s.max.is_finite())
            .map(|(n, s)| (n, *s))
    }
}
