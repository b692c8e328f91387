//! VTU snapshots of particles and facets at evenly spaced steps, with their `.pvd` series.

use crate::integrator::Part;
use crate::model::Model;
use crate::output::{self, PvdSeries};
use glam::DVec3;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

/// Global views of u, v, θ over model particles (first copy of each particle).
pub(crate) fn global_fields(
    model: &Model,
    parts: &[Part<'_>],
) -> (Vec<DVec3>, Vec<DVec3>, Vec<DVec3>) {
    let np = model.n_particles();
    let (mut u, mut v, mut th) = (vec![DVec3::ZERO; np], vec![DVec3::ZERO; np], Vec::new());
    let rot = model.ndof() == 6;
    if rot {
        th = vec![DVec3::ZERO; np];
    }
    let mut seen = vec![false; np];
    for p in parts {
        let n = p.domain.ndof;
        for (lp, &gp) in p.domain.global.iter().enumerate() {
            let g = gp as usize;
            if seen[g] {
                continue;
            }
            seen[g] = true;
            let b = lp * n;
            u[g] = DVec3::new(p.state.u[b], p.state.u[b + 1], p.state.u[b + 2]);
            v[g] = DVec3::new(p.state.v[b], p.state.v[b + 1], p.state.v[b + 2]);
            if rot {
                th[g] = DVec3::new(p.state.u[b + 3], p.state.u[b + 4], p.state.u[b + 5]);
            }
        }
    }
    (u, v, th)
}

/// Whether `name` is one of the snapshot files a run writes (`particles.pvd`, `facets.pvd`,
/// `particles_NNNN.vtu`, `facets_NNNN.vtu` with 4 or more digits, and a distributed run's
/// `particles_NNNN.pvtu`, `facets_NNNN.pvtu` and pieces `particles_NNNN_rR.vtu`,
/// `facets_NNNN_rR.vtu`); its number for a `.vtu` or `.pvtu`.
pub(crate) fn snapshot_file(name: &str) -> Option<Option<usize>> {
    if name == "particles.pvd" || name == "facets.pvd" {
        return Some(None);
    }
    let all_digits = |d: &str| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit());
    let (stem, piece) = match name.strip_suffix(".pvtu") {
        Some(stem) => (stem, false),
        None => (name.strip_suffix(".vtu")?, true),
    };
    let rest = stem
        .strip_prefix("particles_")
        .or_else(|| stem.strip_prefix("facets_"))?;
    let digits = match rest.split_once("_r") {
        Some((d, rank)) if piece && all_digits(rank) => d,
        Some(_) => return None,
        None => rest,
    };
    if digits.len() < 4 || !all_digits(digits) {
        return None;
    }
    digits.parse().ok().map(Some)
}

/// A distributed run's share of the snapshots ([`super::RunOptions::pieces`]): every rank
/// writes a piece of each snapshot with the facets whose state is current on it (those of
/// its assembly chunks) and the particles it owns, `particles_NNNN_rR.vtu` and
/// `facets_NNNN_rR.vtu` (R its rank), with the model ids of their rows (`particle_id`,
/// `facet_id`); rank 0 also writes `particles_NNNN.pvtu` and `facets_NNNN.pvtu` naming the
/// pieces of every rank, and the `.pvd` series lists the `.pvtu` files. The pieces of all
/// ranks hold every facet and particle exactly once.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pieces {
    /// This rank.
    pub rank: usize,
    /// Ranks of the run.
    pub ranks: usize,
    /// The model facets of this rank's piece, ascending.
    pub facets: Vec<u32>,
    /// The model particles of this rank's piece, ascending.
    pub particles: Vec<u32>,
}

/// Whether this process writes the `.pvd` series (and the `.pvtu` files): a single process,
/// or rank 0 of a distributed run.
fn writes_series(pieces: &Option<Arc<Pieces>>) -> bool {
    match pieces {
        Some(p) => p.rank == 0,
        None => true,
    }
}

impl Pieces {
    /// File name of a snapshot's piece of `rank` (`series`: "particles" or "facets").
    pub fn piece_name(series: &str, number: usize, rank: usize) -> String {
        format!("{series}_{number:04}_r{rank}.vtu")
    }
}

/// Remove the snapshot files ([`snapshot_file`]: `.vtu`, a distributed run's `.pvtu` and
/// `_rR.vtu` pieces, `.pvd`) of an earlier run from `dir`, keeping the snapshots numbered
/// below `keep` (a restart's) and the `.pvd` files when `keep > 0`; a note saying how many
/// were removed, if any. Other files are never touched.
pub(crate) fn remove_stale(dir: &Path, keep: usize) -> Result<Option<String>, String> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| format!("{}: cannot list: {e}", dir.display()))?;
    let mut removed = 0usize;
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(kind) = name.to_str().and_then(snapshot_file) else {
            continue;
        };
        let stale = match kind {
            Some(k) => k >= keep,
            None => keep == 0,
        };
        if stale {
            let path = e.path();
            std::fs::remove_file(&path)
                .map_err(|e| format!("{}: cannot remove a stale snapshot: {e}", path.display()))?;
            removed += 1;
        }
    }
    Ok((removed > 0).then(|| {
        format!(
            "removed {removed} snapshot file(s) of an earlier run from {} (particles_NNNN.vtu, facets_NNNN.vtu, their .pvtu and _rR.vtu pieces, *.pvd)",
            dir.display()
        )
    }))
}

/// The snapshot series of a run: `output.snapshots: N` writes N snapshots, the state at t = 0
/// not counted nor written: snapshot k (k = 1 … N) after macro step ⌈k n / N⌉ of the n steps
/// of the run, so the last is the end state. With N > n one is written after every step (n
/// files). A run that stops early (unstable, NaN, an output error) writes its last finite
/// state as one more snapshot if fewer than N were written. Files `particles_0000.vtu`,
/// `facets_0000.vtu`, … numbered from 0 in the order written, listed in `particles.pvd` and
/// `facets.pvd`.
///
/// **Writer thread.** The time loop only gathers a snapshot's fields (u, v, θ per particle;
/// damage, crack opening, tractions, level per facet: owned copies) and hands them to a
/// writer thread over a bounded queue ([`QUEUE`] snapshots waiting, one more being written);
/// the thread encodes them (single precision, zlib, base64: [`output::write_particles_vtu`],
/// [`output::write_facets_vtu`], the same functions and so the same bytes as writing them on
/// the loop's thread) and adds each file to its `.pvd` after the file is complete. The loop
/// waits only when the queue is full. The first failed write stops the writer (later
/// snapshots are dropped, not written out of order); [`Snapshots::error`] (read after every
/// step) and [`Snapshots::write`] report it, and the run ends with status `error` and the
/// file named. [`Snapshots::flush`] waits until every snapshot handed over is on disk (before
/// a checkpoint, which lists them); [`Snapshots::finish`] drains the queue and ends the
/// thread (at the end of every run: completed, interrupted or failed), and so does dropping
/// the series. With [`super::RunOptions::inline_snapshots`] every snapshot is written on the
/// loop's thread instead (the reference the tests compare the writer with).
pub(crate) struct Snapshots {
    /// Snapshots handed over (or written) so far, a restart's earlier ones included.
    count: usize,
    /// Those of the run a restart continues (written before this process).
    first: usize,
    /// Their times [s].
    pub times: Vec<f64>,
    /// Snapshots asked for (`output.snapshots`).
    wanted: u64,
    /// Macro steps of the run.
    n_steps: u64,
    /// The output folder.
    dir: PathBuf,
    /// The writer thread and its queue; `None` once finished.
    writer: Option<Writer>,
    /// Write on the calling thread instead (the writer's reference): the encoder itself.
    inline: Option<Encoder>,
    /// What the writer thread reports.
    shared: Arc<Shared>,
    /// A distributed run's share ([`Pieces`]); `None`: whole files.
    pieces: Option<Arc<Pieces>>,
}

/// Snapshots that may wait in the writer's queue besides the one being written: the loop
/// runs ahead by at most this many snapshots' fields (the dog-bone's: about 5 MB each).
pub(crate) const QUEUE: usize = 1;

/// One snapshot's fields, owned, on their way to the writer (a piece's rows only, in the
/// order of its [`Pieces`] lists).
struct Job {
    /// Its number (file names `particles_NNNN.vtu`, `facets_NNNN.vtu`).
    number: usize,
    /// Its time [s].
    t: f64,
    u: Vec<DVec3>,
    v: Vec<DVec3>,
    theta: Vec<DVec3>,
    damage: Vec<f64>,
    opening: Vec<f64>,
    stress: Vec<[f64; 3]>,
    level: Vec<u32>,
}

/// What encodes and writes the files: the run's constant data and the two series.
struct Encoder {
    dir: PathBuf,
    particles: PvdSeries,
    facets: PvdSeries,
    /// The facets' geometry and material, encoded once.
    mesh: output::FacetMesh,
    /// Reference positions [m] and radii [m] of the particles (a piece's: its particles).
    x0: Vec<DVec3>,
    radius: Vec<f64>,
    /// A distributed run's piece: this rank's share.
    pieces: Option<Arc<Pieces>>,
    /// Whether the particles have rotations (the `.pvtu` declares the arrays).
    rotations: bool,
}

impl Encoder {
    /// Write both files of `job`, each added to its series once complete (a piece: this
    /// rank's pieces; on rank 0 also the `.pvtu` files, added to the series).
    fn write(&mut self, job: &Job) -> Result<(), String> {
        let n = job.number;
        let piece = self.pieces.as_deref();
        let name = |series: &str| match piece {
            Some(p) => Pieces::piece_name(series, n, p.rank),
            None => format!("{series}_{n:04}.vtu"),
        };
        let pname = name("particles");
        output::write_particles_vtu(
            &self.dir.join(&pname),
            &output::ParticleSnapshot {
                x0: &self.x0,
                u: &job.u,
                v: &job.v,
                theta: &job.theta,
                radius: &self.radius,
                ids: piece.map_or(&[], |p| &p.particles),
            },
        )?;
        let pname = self.parallel("particles", n, false)?.unwrap_or(pname);
        if writes_series(&self.pieces) {
            self.particles.add(job.t, &pname)?;
        }
        let fname = name("facets");
        output::write_facets_vtu(
            &self.dir.join(&fname),
            &self.mesh,
            &output::FacetSnapshot {
                damage: &job.damage,
                crack_opening: &job.opening,
                stress: &job.stress,
                level: &job.level,
                ids: piece.map_or(&[], |p| &p.facets),
            },
        )?;
        let fname = self.parallel("facets", n, true)?.unwrap_or(fname);
        if writes_series(&self.pieces) {
            self.facets.add(job.t, &fname)?;
        }
        Ok(())
    }

    /// On rank 0 of a distributed run: write `{series}_NNNN.pvtu` naming every rank's piece
    /// and return its name; `None` elsewhere.
    fn parallel(&self, series: &str, n: usize, cell: bool) -> Result<Option<String>, String> {
        let Some(p) = self.pieces.as_deref().filter(|p| p.rank == 0) else {
            return Ok(None);
        };
        let name = format!("{series}_{n:04}.pvtu");
        let pieces: Vec<String> = (0..p.ranks)
            .map(|r| Pieces::piece_name(series, n, r))
            .collect();
        let arrays = if cell {
            output::facet_parrays()
        } else {
            output::particle_parrays(self.rotations)
        };
        output::write_pvtu(&self.dir.join(&name), &arrays, cell, &pieces)?;
        Ok(Some(name))
    }
}

/// State shared between the loop and the writer thread.
#[derive(Default)]
struct Shared {
    /// Set with the first failed write (read after every step: one atomic load).
    failed: AtomicBool,
    /// That failure's message, naming the file.
    error: Mutex<Option<String>>,
    /// Snapshots the writer has finished with (written, or dropped after a failure).
    done: Mutex<usize>,
    /// Signalled after each of them.
    progress: Condvar,
}

impl Shared {
    fn error(&self) -> Option<String> {
        if !self.failed.load(Ordering::Acquire) {
            return None;
        }
        let e = self.error.lock().unwrap_or_else(|p| p.into_inner());
        e.clone()
    }
    fn fail(&self, e: String) {
        let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
        if slot.is_none() {
            *slot = Some(e);
        }
        self.failed.store(true, Ordering::Release);
    }
    fn finished_one(&self) {
        *self.done.lock().unwrap_or_else(|p| p.into_inner()) += 1;
        self.progress.notify_all();
    }
}

/// The writer thread and the sending end of its queue.
struct Writer {
    queue: SyncSender<Job>,
    thread: JoinHandle<()>,
}

impl Writer {
    fn spawn(mut enc: Encoder, shared: Arc<Shared>) -> Result<Writer, String> {
        let (queue, jobs) = sync_channel::<Job>(QUEUE);
        let thread = std::thread::Builder::new()
            .name("ldpm-snapshots".into())
            .spawn(move || {
                for job in jobs {
                    if !shared.failed.load(Ordering::Acquire) {
                        // A panic in the encoder is an error of this snapshot, not a lost
                        // thread: the loop still learns of it and the queue still drains.
                        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                            enc.write(&job)
                        }))
                        .unwrap_or_else(|_| {
                            Err(format!(
                                "{}: the snapshot writer panicked while writing snapshot {}",
                                enc.dir.display(),
                                job.number
                            ))
                        });
                        if let Err(e) = r {
                            shared.fail(e);
                        }
                    }
                    shared.finished_one();
                }
            })
            .map_err(|e| format!("cannot start the snapshot writer thread: {e}"))?;
        Ok(Writer { queue, thread })
    }
}

impl Snapshots {
    /// `wanted` snapshots over `n_steps` macro steps of `model` into `dir`, written by a
    /// writer thread (`inline`: on the caller's thread).
    pub fn new(
        dir: &Path,
        model: &Model,
        wanted: usize,
        n_steps: u64,
        inline: bool,
        pieces: Option<Arc<Pieces>>,
    ) -> Result<Self, String> {
        Self::start(
            Self::encoder(dir, model, pieces),
            wanted,
            n_steps,
            0,
            Vec::new(),
            inline,
        )
    }

    /// The encoder of the whole model, or of a piece's facets and particles.
    fn encoder(dir: &Path, model: &Model, pieces: Option<Arc<Pieces>>) -> Encoder {
        let nf = model.facets.len();
        let mut material = vec![0u32; nf];
        for r in &model.ranges {
            material[r.start..r.end].fill(r.material as u32);
        }
        let facets: Vec<usize> = match &pieces {
            Some(p) => p.facets.iter().map(|&k| k as usize).collect(),
            None => (0..nf).collect(),
        };
        let pairs: Vec<(u32, u32)> = facets
            .iter()
            .map(|&k| (model.facets.i[k], model.facets.j[k]))
            .collect();
        let material: Vec<u32> = facets.iter().map(|&k| material[k]).collect();
        let triangles: Option<Vec<[DVec3; 3]>> = model
            .facet_vertices
            .as_deref()
            .map(|t| facets.iter().map(|&k| t[k]).collect());
        let (x0, radius) = match &pieces {
            Some(p) => (
                p.particles.iter().map(|&i| model.x0[i as usize]).collect(),
                p.particles
                    .iter()
                    .map(|&i| model.radius[i as usize])
                    .collect(),
            ),
            None => (model.x0.clone(), model.radius.clone()),
        };
        Encoder {
            particles: PvdSeries::new(&dir.join("particles.pvd")),
            facets: PvdSeries::new(&dir.join("facets.pvd")),
            mesh: output::FacetMesh::new(
                &model.x0,
                &pairs,
                triangles.as_deref(),
                &material,
                &model.material_names,
            ),
            dir: dir.to_path_buf(),
            x0,
            radius,
            pieces,
            rotations: model.ndof() == 6,
        }
    }

    fn start(
        enc: Encoder,
        wanted: usize,
        n_steps: u64,
        count: usize,
        times: Vec<f64>,
        inline: bool,
    ) -> Result<Self, String> {
        let shared = Arc::new(Shared::default());
        let dir = enc.dir.clone();
        let pieces = enc.pieces.clone();
        let (writer, inline) = if inline {
            (None, Some(enc))
        } else {
            (Some(Writer::spawn(enc, shared.clone())?), None)
        };
        Ok(Snapshots {
            count,
            first: count,
            times,
            wanted: wanted as u64,
            n_steps,
            dir,
            writer,
            inline,
            shared,
            pieces,
        })
    }

    /// The series of a restarted run: the snapshots at `times` were written (files
    /// `particles_0000.vtu`..., or a distributed run's `particles_0000.pvtu`..., in `dir`);
    /// the `.pvd` files are rewritten to list exactly them (on a distributed run's rank 0:
    /// `pieces`) and the numbering continues after them.
    #[allow(clippy::too_many_arguments)]
    pub fn resume(
        dir: &Path,
        model: &Model,
        wanted: usize,
        n_steps: u64,
        times: &[f64],
        files: &mut Vec<String>,
        inline: bool,
        pieces: Option<Arc<Pieces>>,
    ) -> Result<Self, String> {
        // A distributed run's series lists the `.pvtu` files (rank 0 writes it).
        let writes = writes_series(&pieces);
        let mut enc = Self::encoder(dir, model, pieces);
        // Each earlier snapshot as it was written: a `.pvtu` by a distributed run, else a
        // `.vtu` (a restart may change the number of ranks).
        let name = |series: &str, k: usize| {
            let p = format!("{series}_{k:04}.pvtu");
            if dir.join(&p).exists() {
                p
            } else {
                format!("{series}_{k:04}.vtu")
            }
        };
        for (k, &t) in times.iter().enumerate().filter(|_| writes) {
            enc.particles.add(t, &name("particles", k))?;
            enc.facets.add(t, &name("facets", k))?;
        }
        if !times.is_empty() && writes {
            files.push(dir.join("particles.pvd").display().to_string());
            files.push(dir.join("facets.pvd").display().to_string());
        }
        Self::start(enc, wanted, n_steps, times.len(), times.to_vec(), inline)
    }

    /// Whether a snapshot is due after macro step `step` (≥ 1): it is ⌈k n / N⌉ for some
    /// k in 1 … N (n the run's steps, N the snapshots asked for); or the run stopped there
    /// (`stopped`) with fewer than N written.
    pub fn due(&self, step: u64, stopped: bool) -> bool {
        due(self.wanted, self.n_steps, self.count as u64, step, stopped)
    }

    /// The writer's first failure (the file and why), if it failed: one atomic load.
    pub fn error(&self) -> Option<String> {
        self.shared.error()
    }

    /// Hand the particle and facet snapshots at time `t` to the writer (waiting while its
    /// queue is full); the first adds the two `.pvd` files to `files`. An error: the writer
    /// failed on an earlier snapshot (this one is not written), or the inline write failed.
    pub fn write(
        &mut self,
        model: &Model,
        parts: &[Part<'_>],
        t: f64,
        files: &mut Vec<String>,
    ) -> Result<(), String> {
        // The facet fields first: in a distributed run whose chunks moved they are a
        // collective (`Domain::facet_snapshot`), which every rank must join even if its own
        // writer has just failed (the error below then ends the job through the run's hook).
        let (u, v, theta) = global_fields(model, parts);
        let nf = model.n_facets();
        let mut damage = vec![0.0; nf];
        let mut opening = vec![0.0; nf];
        let mut stress = vec![[0.0; 3]; nf];
        let mut level = vec![0u32; nf];
        for p in parts {
            let (fields, sigma) = p.domain.facet_snapshot(&p.state.u);
            for (k, (f, s)) in fields.iter().zip(sigma).enumerate() {
                let m = p.domain.facet_model_ids()[k] as usize;
                damage[m] = f.damage;
                opening[m] = f.crack_opening;
                stress[m] = s;
                level[m] = p.level as u32;
            }
        }
        if let Some(e) = self.error() {
            return Err(e);
        }
        let mut job = Job {
            number: self.count,
            t,
            u,
            v,
            theta,
            damage,
            opening,
            stress,
            level,
        };
        if let Some(p) = self.pieces.as_deref() {
            // This rank's rows only: its facets (their state is current here) and particles.
            fn pick<T: Copy>(v: &[T], ids: &[u32]) -> Vec<T> {
                ids.iter().map(|&k| v[k as usize]).collect()
            }
            let (f, q) = (&p.facets, &p.particles);
            job.u = pick(&job.u, q);
            job.v = pick(&job.v, q);
            if !job.theta.is_empty() {
                job.theta = pick(&job.theta, q);
            }
            job.damage = pick(&job.damage, f);
            job.opening = pick(&job.opening, f);
            job.stress = pick(&job.stress, f);
            job.level = pick(&job.level, f);
        }
        if let Some(enc) = &mut self.inline {
            enc.write(&job)?;
        } else {
            let w = self.writer.as_ref().ok_or_else(|| {
                format!(
                    "{}: snapshot {} after the writer was finished",
                    self.dir.display(),
                    job.number
                )
            })?;
            if w.queue.send(job).is_err() {
                return Err(self.error().unwrap_or_else(|| {
                    format!("{}: the snapshot writer thread ended", self.dir.display())
                }));
            }
        }
        self.times.push(t);
        if self.count == 0 && writes_series(&self.pieces) {
            files.push(self.dir.join("particles.pvd").display().to_string());
            files.push(self.dir.join("facets.pvd").display().to_string());
        }
        self.count += 1;
        Ok(())
    }

    /// Wait until every snapshot handed over is written (or the writer failed): the files a
    /// checkpoint lists are then complete. The writer's error, if any.
    pub fn flush(&self) -> Result<(), String> {
        if self.writer.is_some() {
            let mut done = self.shared.done.lock().unwrap_or_else(|p| p.into_inner());
            while *done < self.sent() {
                done = self
                    .shared
                    .progress
                    .wait(done)
                    .unwrap_or_else(|p| p.into_inner());
            }
        }
        self.error().map_or(Ok(()), Err)
    }

    /// Snapshots handed to the writer thread (those of a restart's earlier run excluded).
    fn sent(&self) -> usize {
        self.count - self.first
    }

    /// Drain the queue, end the writer thread and report its first failure: at the end of
    /// every run. Later calls return the same result.
    pub fn finish(&mut self) -> Result<(), String> {
        if let Some(w) = self.writer.take() {
            drop(w.queue);
            if w.thread.join().is_err() {
                self.shared.fail(format!(
                    "{}: the snapshot writer thread panicked",
                    self.dir.display()
                ));
            }
        }
        self.error().map_or(Ok(()), Err)
    }
}

impl Drop for Snapshots {
    /// A series dropped without [`Snapshots::finish`] (a panic in the loop) still drains
    /// its queue: the snapshots handed over are written.
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

/// [`Snapshots::due`] on its numbers: `wanted` snapshots over `n_steps`, `count` written.
fn due(wanted: u64, n_steps: u64, count: u64, step: u64, stopped: bool) -> bool {
    if wanted == 0 || step == 0 || step > n_steps {
        return false;
    }
    if stopped && step < n_steps {
        return count < wanted;
    }
    let (n, w, s) = (u128::from(n_steps), u128::from(wanted), u128::from(step));
    // The smallest k whose step ⌈k n / N⌉ is at least `step` (k n / N > step − 1), and
    // whether its step is this one.
    let k = (s - 1) * w / n + 1;
    k <= w && (k * n).div_ceil(w) == s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The steps a schedule of `wanted` snapshots over `n` steps writes (a completed run).
    fn schedule(wanted: u64, n: u64) -> Vec<u64> {
        (0..=n).filter(|&k| due(wanted, n, 0, k, false)).collect()
    }

    #[test]
    fn n_snapshots_are_written_evenly_and_the_last_at_the_end() {
        assert_eq!(schedule(5, 334), vec![67, 134, 201, 268, 334]);
        assert_eq!(schedule(3, 1175), vec![392, 784, 1175]);
        assert_eq!(schedule(1, 7), vec![7]);
        assert_eq!(schedule(4, 4), vec![1, 2, 3, 4]);
        // More snapshots than steps: one after every step.
        assert_eq!(schedule(10, 3), vec![1, 2, 3]);
        assert_eq!(schedule(0, 3), Vec::<u64>::new());
        // Exactly N for any N ≤ n, always ending at n, strictly increasing.
        for n in [1u64, 2, 3, 10, 97, 1000] {
            for w in 1..=n.min(40) {
                let s = schedule(w, n);
                assert_eq!(s.len() as u64, w, "{w} over {n}");
                assert_eq!(*s.last().unwrap(), n);
                assert!(s.windows(2).all(|p| p[0] < p[1]));
            }
        }
        // No overflow for the largest counts.
        let big = u64::MAX / 2;
        assert!(due(
            big,
            crate::run::MAX_STEPS,
            0,
            crate::run::MAX_STEPS,
            false
        ));
        // A run that stops early writes one more while fewer than N were written.
        assert!(due(5, 100, 2, 7, true));
        assert!(!due(5, 100, 5, 7, true));
    }

    #[test]
    fn only_our_snapshot_files_are_stale() {
        assert_eq!(snapshot_file("facets_0003.vtu"), Some(Some(3)));
        assert_eq!(snapshot_file("particles_12345.vtu"), Some(Some(12345)));
        assert_eq!(snapshot_file("facets.pvd"), Some(None));
        // A distributed run's: the .pvtu and the pieces of every rank.
        assert_eq!(snapshot_file("facets_0003.pvtu"), Some(Some(3)));
        assert_eq!(snapshot_file("particles_0012_r0.vtu"), Some(Some(12)));
        assert_eq!(snapshot_file("facets_0003_r17.vtu"), Some(Some(3)));
        for other in [
            "facets_003.vtu",
            "facets_00a3.vtu",
            "facets_0003.vtu.bak",
            "mesh_facets.vtu",
            "history.csv",
            "my_particles_0001.vtu",
            "other.pvd",
            "facets_0003_r.vtu",
            "facets_0003_rx.vtu",
            "facets_0003_r1.pvtu",
            "facets_003.pvtu",
        ] {
            assert_eq!(snapshot_file(other), None, "{other}");
        }
        let dir = std::env::temp_dir().join(format!("ldpm-stale-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for f in [
            "facets_0000.vtu",
            "facets_0001.vtu",
            "facets_0002.vtu",
            "particles_0002.vtu",
            "facets.pvd",
            "notes.vtu",
            "history.csv",
        ] {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        let names = |d: &Path| {
            let mut v: Vec<String> = std::fs::read_dir(d)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        };
        // A restart after 2 snapshots keeps 0000, 0001 and the series.
        let note = remove_stale(&dir, 2).unwrap().unwrap();
        assert!(
            note.starts_with("removed 2 snapshot file(s) of an earlier run from "),
            "{note}"
        );
        assert_eq!(
            names(&dir),
            [
                "facets.pvd",
                "facets_0000.vtu",
                "facets_0001.vtu",
                "history.csv",
                "notes.vtu"
            ]
        );
        // A fresh run removes every one of them, and nothing else.
        remove_stale(&dir, 0).unwrap().unwrap();
        assert_eq!(names(&dir), ["history.csv", "notes.vtu"]);
        assert_eq!(remove_stale(&dir, 0).unwrap(), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
