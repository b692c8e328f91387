//! `ldpm run` on several MPI ranks (feature `mpi`, issue 14): `mpirun -np N ldpm run SCENE`.
//!
//! **Owner-computes** (every integrator of the workspace — central difference,
//! Gravouil–Combescure, Prakash–Hjelmstad — with every material and boundary;
//! [`ldpm_engine::dist::owner`]): each rank advances only the particles it owns (a Morton key
//! range), one `MPI_Alltoallv` before each force evaluation brings the u, θ of its ghosts
//! from their owners, one after it the slot forces of other ranks' chunks on its particles,
//! and every per-DOF sum is the tree's from every rank's pieces (an `MPI_Allgatherv` of a
//! few values); the state is gathered (`MPI_Allgatherv` of the owned DOFs) only before a
//! history row (the monitors' DOFs, to rank 0) and a snapshot or a stop (all of it), and a
//! checkpoint's pieces hold each rank's own. What follows describes the replicated path,
//! which a plugin integrator that does not declare `Stepper::owner_computes` (and
//! `LDPM_DIST_REPLICATED=1`) takes: every rank advances every particle.
//!
//! Every rank loads and prepares the same scene (the same bits: building is deterministic) and
//! runs the same time loop. The facet work — the force kernels, nearly all of a step — is
//! divided: each part's assembly chunks are partitioned over the ranks by
//! [`ldpm_engine::dist::partition`] (recursive bisection of the Morton order, weighted by
//! facets × evaluations per coarse step), each rank evaluates only its chunks, and one
//! `MPI_Allgatherv` per force evaluation hands every rank the other chunks' slot forces (and,
//! on recorded steps, their stored-energy partials). Each rank then sums every particle's slots
//! in the single-process order and advances every particle, so every rank holds the state of
//! one process, bit for bit, and history.csv (written by rank 0 alone) is the single-process
//! file. The particle state is replicated (every rank advances every particle), and the bytes a
//! rank receives per evaluation are the slot forces of the chunks it does not own (and, for a
//! law with a volumetric stress, their facets' A ℓ t_V). The facets are not: once partitioned,
//! each rank keeps the facets (geometry, history, tractions, slot numbers) of its own chunks
//! only (`Domain::keep_own_chunks`) and the model's copy is dropped once the outputs are open
//! (`RunOptions::release_model_facets`), so after set-up a rank's memory for facets is mostly
//! its share (8 bytes of ids per facet, the slot buffers and, for a law with a volumetric
//! stress, the A ℓ t_V of every facet stay whole); set-up itself still builds the whole
//! model and domains on every rank.
//!
//! Only a chunk's owner keeps its facets' material history and tractions current, and a rank
//! computes the tet volumetric strains ε_V of only the tets its chunks' facets read
//! (`Domain::needed_tets`): at a checkpoint each rank writes the history and tractions of the
//! chunks it owns (and, owner-computes, the state of the particles it advances) to its own
//! piece (`checkpoint.pieces/`, [`ldpm_engine::checkpoint`]) with the ε_V of the tets its
//! chunks' facets read, rank 0 the rest (the integrator's own state, the ledger and counters)
//! and the list of pieces: nothing is gathered to rank 0 for it. A restart on any number of ranks
//! restores each rank after its domains are partitioned (`restore`): it reads every piece's
//! table of contents, and the values of only the pieces that hold the chunks it keeps and the
//! DOFs it advances, once (its own piece alone on the partition that wrote them). Snapshots
//! are parallel VTU: each rank writes the pieces of its chunks' facets and its particles
//! ([`run::Pieces`]), rank 0 the `.pvtu` files and the series.
//!
//! Rebalancing (`--rebalance-every N`, [`ldpm_engine::dist::rebalance`]): each rank times the
//! chunks it evaluates; every N macro steps the times ride with a force exchange, every rank
//! computes the same new cut from them, and between the next two macro steps the history and
//! tractions of the chunks that change hands go from their old owners to the new ones, with
//! their facets when the new owner does not hold them ([`ChunkExchange::send_chunks`], one
//! `MPI_Alltoallv` per array). The snapshot pieces stay
//! those of the first partition.
//!
//! Stops: a signal on any rank is agreed at the next force evaluation (its number rides with
//! the exchange's all-gather; under owner-computes, whose force exchanges need none, with the
//! next fixed-length all-gather: the corrector's tree pieces, a kinetic-energy reduction or an
//! interface's rows), so every rank ends at the same step boundary with status `interrupted`; a
//! rank that dies makes `mpirun` end the others; a rank-0 failure that the others cannot see
//! (an output error) aborts the job after rank 0 has printed its summary.

use crate::cli::Failure;
use crate::summary_text;
use ldpm_engine::dist::rebalance::chunk_order;
use ldpm_engine::dist::{
    chunks_by_rank, partition, Advance, ChunkExchange, ChunkMove, ForcePlan, LevelView, OwnerPlan,
    Owners, Reads, Rebalance,
};
use ldpm_engine::exec::Exec;
use ldpm_engine::model::Assembly;
use ldpm_engine::registry::Registry;
use ldpm_engine::run::{self, RunOptions, Status};
use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::{Communicator, SimpleCommunicator};
use mpi::traits::*;
use mpi::Count;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::atomic::{AtomicI32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Whether this process was started by an MPI launcher (`mpirun`, `srun`): the environment of
/// Open MPI, MPICH/PMI or PMIx. A plain `ldpm run` of a feature build does not start MPI.
pub fn launched() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"]
        .iter()
        .any(|v| std::env::var_os(v).is_some())
}

/// The signal number every rank agreed on (0: none): the run loops' interrupt flag.
static AGREED: AtomicI32 = AtomicI32::new(0);

/// The options of `ldpm run` that a distributed run uses.
pub struct RunArgs {
    /// Scene file.
    pub scene: PathBuf,
    /// `--summary`.
    pub summary: Option<PathBuf>,
    /// `--out`.
    pub out: Option<PathBuf>,
    /// `--restart`.
    pub restart: Option<PathBuf>,
    /// `--profile`.
    pub profile: bool,
    /// `--stop-after`.
    pub stop_after: Option<u64>,
    /// `--rebalance-every` [macro steps] (0: never).
    pub rebalance_every: u64,
}

/// `ldpm run` under an MPI launcher: `None` when the world has one rank (the caller runs the
/// scene as usual, so `-np 1` is the plain run), else the distributed run's result.
pub fn run(args: &RunArgs, reg: &Registry, exec: &Exec) -> Option<Result<(), Failure>> {
    let Some((universe, level)) = mpi::initialize_with_threading(mpi::Threading::Serialized) else {
        return Some(Err(Failure::new("MPI could not be initialised", 2)));
    };
    let world = universe.world();
    let size = world.size() as usize;
    if size == 1 {
        return None;
    }
    if level < mpi::Threading::Serialized {
        return Some(Err(Failure::new(
            format!(
                "the MPI library gives thread level {level:?}; a distributed run needs Serialized"
            ),
            2,
        )));
    }
    let rank = world.rank() as usize;
    // Set-up work the ranks share (`Stepper::share_setup`) waits for `distribute`.
    ldpm_engine::integrator::set_shared_setup(true);
    let loaded = load(args, reg, exec, rank);
    // Agree that every rank has loaded the scene before any enters a collective (the
    // exchanges' communicators, the time loop): a failure on some ranks only (a file one of
    // them cannot read) must not leave the others waiting. (A restart's checkpoint is read
    // once the domains are partitioned, and agreed on then: `restore`.)
    let mut failed = vec![0u8; size];
    world.all_gather_into(&u8::from(loaded.is_err()), &mut failed[..]);
    let r = match loaded {
        Err(f) => Err(f),
        Ok(_) if failed.contains(&1) => {
            let ranks: Vec<usize> = (0..size).filter(|&r| failed[r] == 1).collect();
            Err(others_failed(
                args,
                rank,
                &format!("rank(s) {ranks:?} could not load the scene"),
            ))
        }
        Ok((prep, signal)) => {
            let mut ready = distribute(prep, args.rebalance_every, signal, &world, rank, size);
            restore(args, &mut ready, &world, rank, size)
                .and_then(|()| distributed(args, exec, &world, rank, ready))
        }
    };
    Some(report(&world, rank, size, r, universe))
}

/// The [`RunOptions::on_output_error`] of a distributed run: an output of this rank failed
/// (a file not written), which the other ranks cannot see — they would wait for this one in
/// the next exchange — so report it and end the job.
fn abort_on_output_error(message: &str) {
    let world = SimpleCommunicator::world();
    eprintln!("error: rank {}: {message}", world.rank());
    world.abort(1);
}

/// End a distributed run on every rank: the first rank with an error message prints it (rank 0
/// for a failure every rank shares: a refused option, a bad scene), and then every rank waits
/// for the others before it returns — `mpirun`
/// ends the job at the first rank that exits with a non-zero code, which must not cut a report
/// short. The caller prints nothing more (`error: None`).
fn report(
    world: &SimpleCommunicator,
    rank: usize,
    size: usize,
    r: Result<(), Failure>,
    universe: mpi::environment::Universe,
) -> Result<(), Failure> {
    let mut speaks = vec![0u8; size];
    let has_message = matches!(&r, Err(Failure { error: Some(_), .. }));
    world.all_gather_into(&u8::from(has_message), &mut speaks[..]);
    if let Err(Failure { error: Some(e), .. }) = &r {
        // The first rank with a message speaks for all: rank 0 for every shared failure.
        if speaks[..rank].iter().all(|&s| s == 0) {
            let who = if rank == 0 {
                String::new()
            } else {
                format!("rank {rank}: ")
            };
            match e.downcast_ref::<Verbatim>() {
                Some(Verbatim(text)) => eprint!("{who}{text}"),
                None => eprintln!("error: {who}{e:#}"),
            }
        }
    }
    world.barrier();
    drop(universe);
    match r {
        Ok(()) => Ok(()),
        Err(f) => Err(Failure {
            error: None,
            code: f.code,
        }),
    }
}

/// A failure's text printed as it is (a single process's summary text of a scene it cannot
/// run), not as `error: …`.
#[derive(Debug)]
struct Verbatim(String);

impl std::fmt::Display for Verbatim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// A scene prepared on one rank, its domains' exchanges set.
struct Ready {
    prep: crate::Prepared,
    exchanges: Vec<Arc<MpiExchange>>,
    /// This rank's share of the snapshots.
    pieces: Arc<run::Pieces>,
}

/// The failure of a rank that could go on while other ranks could not (they print their own
/// messages): rank 0, which writes the `--summary` file, writes one with status `error` and
/// `what` failed, so the file does not miss (or keep a stale run's) when rank 0 itself was
/// fine.
fn others_failed(args: &RunArgs, rank: usize, what: &str) -> Failure {
    failed_summary(
        args,
        rank,
        Status::Error,
        format!("{what} (their messages are on standard error)"),
    );
    Failure {
        error: None,
        code: 1,
    }
}

/// The summary of a run that fails before its first step, written to the `--summary` file
/// on rank 0 (the rank that writes it).
fn failed_summary(
    args: &RunArgs,
    rank: usize,
    status: Status,
    message: String,
) -> ldpm_engine::run::Summary {
    let s = ldpm_engine::run::Summary::failed(&args.scene.display().to_string(), status, message);
    if let Some(path) = args.summary.as_ref().filter(|_| rank == 0) {
        let text = serde_json::to_string_pretty(&s).expect("summary serialises");
        let _ = ldpm_engine::output::write_atomic(path, text.as_bytes());
    }
    s
}

/// What a single process says and writes (its summary text, and the `--summary` file on rank
/// 0) for a scene or checkpoint it cannot run: the failure of every rank alike.
fn cannot_run(args: &RunArgs, rank: usize, status: Status, message: String) -> Failure {
    let s = failed_summary(args, rank, status, message);
    Failure::new(Verbatim(summary_text(&s)), 1)
}

/// Load and check the scene on this rank; no collective.
fn load(
    args: &RunArgs,
    reg: &Registry,
    exec: &Exec,
    rank: usize,
) -> Result<(crate::Prepared, &'static AtomicI32), Failure> {
    let signal = run::signals::install().map_err(|e| Failure::new(e, 2))?;
    let prep = crate::prepare(&args.scene, reg, exec)
        .map_err(|(status, m)| cannot_run(args, rank, status, m))?;
    Ok((prep, signal))
}

/// A restart: each rank restores its share of the checkpoint into its partitioned domains —
/// the pieces that hold the chunks it keeps and the DOFs it advances, each read once
/// ([`run::restore_checkpoint`]) — and the ranks agree that every rank could before any
/// steps (a collective: a checkpoint one rank cannot use must not leave the others waiting in
/// an exchange). The run then reads only the rest of the main file ([`RunOptions::restored`]).
fn restore(
    args: &RunArgs,
    ready: &mut Ready,
    world: &SimpleCommunicator,
    rank: usize,
    size: usize,
) -> Result<(), Failure> {
    let Some(path) = &args.restart else {
        return Ok(());
    };
    let got = run::restore_checkpoint(&mut ready.prep, path);
    let mine = match &got {
        Ok(r) => [0.0, r.pieces.read as f64, r.pieces.bytes as f64],
        Err(_) => [1.0, 0.0, 0.0],
    };
    let all = world_all_gather(world, &mine);
    let failed: Vec<usize> = (0..size).filter(|&r| all[3 * r] != 0.0).collect();
    match got {
        Err(e) => Err(cannot_run(args, rank, Status::Error, e)),
        Ok(_) if !failed.is_empty() => Err(others_failed(
            args,
            rank,
            &format!(
                "checkpoint {}: rank(s) {failed:?} could not restore their share of it",
                path.display()
            ),
        )),
        Ok(r) => {
            if rank == 0 {
                let read: Vec<usize> = (0..size).map(|q| all[3 * q + 1] as usize).collect();
                let mb: Vec<String> = (0..size)
                    .map(|q| format!("{:.2}", all[3 * q + 2] / 1e6))
                    .collect();
                eprintln!(
                    "distributed: restart from step {}: pieces read per rank {read:?} of the checkpoint's {} ({} MB)",
                    r.step,
                    r.pieces.listed,
                    mb.join(", ")
                );
            }
            Ok(())
        }
    }
}

/// Partition the loaded scene (every rank alike) and set the exchanges: a collective (each
/// exchange duplicates the world communicator).
fn distribute(
    mut prep: crate::Prepared,
    rebalance_every: u64,
    signal: &'static AtomicI32,
    world: &SimpleCommunicator,
    rank: usize,
    size: usize,
) -> Ready {
    // Set-up the ranks share (PrakashHjelmstad's fine flexibility, a column set per rank),
    // while every part is still whole.
    prep.stepper
        .share_setup(rank, size, &mut |mine| world_all_gather(world, mine));
    let h = prep.stepper.macro_step();
    let mut exchanges: Vec<Arc<MpiExchange>> = Vec::new();
    let pieces;
    {
        let parts = prep.stepper.parts();
        let levels: Vec<LevelView<'_>> = parts
            .iter()
            .map(|p| LevelView::of(p.domain, (h / p.state.dt).round().max(1.0) as u32))
            .collect();
        let d = partition(&levels, prep.scene.model.x0.len(), size);
        if rank == 0 {
            eprintln!(
                "distributed: {size} ranks, facet work per coarse step {:?} (imbalance {:.2} %)",
                d.work,
                100.0 * d.imbalance()
            );
            let idle: Vec<usize> = (0..size).filter(|&r| d.work[r] == 0).collect();
            if !idle.is_empty() {
                let chunks: usize = d.chunk_owner.iter().map(Vec::len).sum();
                eprintln!(
                    "note: ranks {idle:?} own no assembly chunk ({chunks} chunks for {size} ranks): \
                     they compute nothing and their snapshot pieces are empty; fewer ranks would do"
                );
            }
        }
        // The snapshot pieces: the facets of this rank's chunks, the particles it owns.
        let mut facets = Vec::new();
        for ((p, owners), ranges) in parts.iter().zip(&d.chunk_owner).zip(&d.chunk_facets) {
            for (&o, r) in owners.iter().zip(ranges) {
                if o as usize == rank {
                    facets.extend(r.clone().map(|k| p.domain.facets.model_id[k]));
                }
            }
        }
        facets.sort_unstable();
        let particles = (0..d.particle_owner.len() as u32)
            .filter(|&i| d.particle_owner[i as usize] as usize == rank)
            .collect();
        pieces = Arc::new(run::Pieces {
            rank,
            ranks: size,
            facets,
            particles,
        });
        // Rebalancing: a decision every `rebalance_every` macro steps;
        // LDPM_REBALANCE_ROTATE=1 (tests) moves every chunk each time.
        let rotate = std::env::var_os("LDPM_REBALANCE_ROTATE").is_some_and(|v| v == "1");
        // Owner-computes (each rank advances its own particles, `dist::owner`) where the
        // stepper and the domains allow it; LDPM_DIST_REPLICATED=1 keeps every particle on
        // every rank (for comparison).
        // Rank 0's environment decides for all (every rank must take the same path).
        let mut replicated =
            u8::from(std::env::var_os("LDPM_DIST_REPLICATED").is_some_and(|v| v == "1"));
        world.process_at_rank(0).broadcast_into(&mut replicated);
        let replicated = replicated == 1;
        let owner_computes =
            !replicated && prep.stepper.owner_computes() && d.particle_cuts.is_some();
        if rank == 0 {
            let why = if owner_computes {
                "owner-computes: each rank advances the particles it owns and exchanges its halo"
            } else if replicated {
                "every rank advances every particle (LDPM_DIST_REPLICATED=1)"
            } else {
                "every rank advances every particle (the integrator's passes need every particle's state)"
            };
            eprintln!("distributed: {why}");
        }
        for ((p, owners), level) in parts.iter().zip(&d.chunk_owner).zip(&levels) {
            let owned: Option<Vec<Range<usize>>> = owner_computes.then(|| {
                (0..size as u32)
                    .map(|r| {
                        d.owned_range(level, r)
                            .expect("particles owned by key ranges")
                    })
                    .collect()
            });
            let rebalance = Rebalance {
                every: rebalance_every,
                rotate,
                ..Rebalance::default()
            };
            let x = Arc::new(MpiExchange::new(
                world,
                rank,
                size,
                p.domain,
                owners,
                chunk_order(level),
                rebalance,
                signal,
                owned,
            ));
            exchanges.push(x.clone());
            assert!(
                p.domain.set_exchange(x).is_ok(),
                "a freshly prepared part's domain has no exchange yet"
            );
        }
    }
    // Each rank keeps the facets of its own chunks (and of its snapshot pieces) only.
    let (mut stored, mut all, mut before, mut after) = (0, 0, 0, 0);
    prep.stepper.each_domain_mut(&mut |d| {
        before += d.bytes().0;
        d.keep_own_chunks();
        after += d.bytes().0;
        stored += d.n_stored_facets();
        all += d.n_facets();
    });
    if rank == 0 {
        eprintln!(
            "distributed: rank 0 keeps the facets of its chunks: {stored} of {all} facets, {:.1} MB of facet data ({:.1} MB for the whole domains)",
            after as f64 / 1e6,
            before as f64 / 1e6
        );
    }
    Ready {
        prep,
        exchanges,
        pieces,
    }
}

/// Run the prepared scene (a collective: every rank runs the same time loop).
fn distributed(
    args: &RunArgs,
    exec: &Exec,
    world: &SimpleCommunicator,
    rank: usize,
    ready: Ready,
) -> Result<(), Failure> {
    let Ready {
        prep,
        exchanges,
        pieces,
    } = ready;
    let opts = RunOptions {
        out_dir: args.out.clone(),
        progress: rank == 0,
        no_files: rank != 0,
        interrupt: Some(&AGREED),
        restart: args.restart.clone(),
        restored: args.restart.is_some(),
        stop_after: args.stop_after,
        checkpoint_collective: true,
        pieces: Some(pieces),
        on_output_error: Some(abort_on_output_error),
        release_model_facets: true,
        at_loop_end: Some(|| {
            if let Some((now, _)) = resident_memory() {
                RESIDENT_AT_END.store(now, Ordering::Relaxed);
            }
        }),
        ..Default::default()
    };
    let s = run::run(prep, &opts, exec);
    let taken = s.steps.saturating_sub(s.restarted_from_step);
    if rank == 0 && taken > 0 {
        // Rank 0's exchanges (every rank receives about as much).
        let mut t = ExchangeStats::default();
        for x in &exchanges {
            let st = x.inner.lock().unwrap_or_else(|e| e.into_inner()).stats;
            t.calls += st.calls;
            t.collectives += st.collectives;
            t.sent += st.sent;
            t.received += st.received;
            t.seconds += st.seconds;
            t.moved += st.moved;
            t.gathered += st.gathered;
            t.gathers += st.gathers;
        }
        eprintln!(
            "distributed: rank 0 per macro step: {:.1} collectives ({:.1} force exchanges), {} bytes sent, {} bytes received, {:.3e} s in them",
            t.collectives as f64 / taken as f64,
            t.calls as f64 / taken as f64,
            8 * t.sent / taken,
            8 * t.received / taken,
            t.seconds / taken as f64
        );
        if t.gathers > 0 {
            eprintln!(
                "distributed: rank 0 gathered state {} times (the monitors' DOFs before a row, to rank 0; the whole state before a snapshot or a stop, to every rank; a checkpoint's state is written in per-rank pieces): {} bytes received in all",
                t.gathers,
                8 * t.gathered
            );
        }
        if args.rebalance_every > 0 {
            let (mut decisions, mut cuts, mut chunks, mut seconds) = (0, 0, 0, 0.0);
            let (mut last, mut max) = (Vec::new(), 0.0f64);
            for x in &exchanges {
                let r = x.owners.stats();
                decisions += r.decisions;
                cuts += r.rebalances;
                chunks += r.chunks_moved;
                seconds += r.move_seconds;
                last.push(format!("{:.1}", 100.0 * r.last_imbalance));
                max = max.max(r.max_imbalance);
            }
            eprintln!(
                "distributed: rebalancing every {} macro steps: {decisions} decisions, {cuts} new cuts, {chunks} chunks moved, rank 0 received {} bytes of chunk state and spent {seconds:.3} s moving chunks; measured imbalance at the last decision {} % per part, at most {:.1} %",
                args.rebalance_every,
                8 * t.moved,
                last.join(" / "),
                100.0 * max
            );
        }
    }
    if rank == 0 {
        let now = RESIDENT_AT_END.load(Ordering::Relaxed);
        if let (Some((_, peak)), true) = (resident_memory(), now > 0) {
            eprintln!(
                "distributed: rank 0 resident memory at the end of the time loop {:.2} GB, at most {:.2} GB (while the whole model was built)",
                now as f64 / 1e9,
                peak as f64 / 1e9
            );
        }
    }
    let code = match s.status {
        Status::Completed => 0,
        Status::Interrupted => u8::try_from(128 + s.signal).unwrap_or(1),
        _ => 1,
    };
    if rank != 0 {
        if s.status == Status::Error {
            // An output error of this rank alone (a snapshot piece): the others are still
            // stepping.
            eprintln!("error: rank {rank}: {}", s.message);
            world.abort(i32::from(code));
        }
        return if code == 0 {
            Ok(())
        } else {
            Err(Failure { error: None, code })
        };
    }
    for note in &s.notes {
        eprintln!("note: {note}");
    }
    if let Some(path) = &args.summary {
        let text = serde_json::to_string_pretty(&s).expect("summary serialises");
        if let Err(e) = ldpm_engine::output::write_atomic(path, text.as_bytes()) {
            // The other ranks wait for this one in `report`.
            eprint!("{}", summary_text(&s));
            return Err(Failure::new(format!("summary not written: {e}"), 1));
        }
    }
    if code != 0 {
        eprint!("{}", summary_text(&s));
        if args.profile {
            eprint!("{}", s.time_breakdown.text());
        }
        if s.status == Status::Error {
            // An output error of rank 0 alone: the others are still stepping.
            world.abort(i32::from(code));
        }
        return Err(Failure { error: None, code });
    }
    print!("{}", summary_text(&s));
    if args.profile {
        print!("{}", s.time_breakdown.text());
    }
    Ok(())
}

/// This process's resident memory when its time loop ended [bytes] (0: not read).
static RESIDENT_AT_END: AtomicU64 = AtomicU64::new(0);

/// This process's resident memory now and at most so far [bytes] (`VmRSS`, `VmHWM` of
/// `/proc/self/status`; `None` where there is no such file).
fn resident_memory() -> Option<(u64, u64)> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(name))?;
        let kb: u64 = line[name.len()..]
            .trim()
            .trim_end_matches("kB")
            .trim()
            .parse()
            .ok()?;
        Some(kb * 1024)
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

/// The MPI state of one domain's exchange, used under its mutex.
struct Inner {
    comm: SimpleCommunicator,
    send: Vec<f64>,
    recv: Vec<f64>,
    counts: Vec<Count>,
    displs: Vec<Count>,
    /// Exchanges made, values this rank sent and received, and the wall time in them [s].
    stats: ExchangeStats,
    /// Per kind of fixed-length all-gather (`ChunkExchange::all_gather_fixed`): every rank's
    /// length, exchanged at its first call.
    fixed_lens: Vec<(usize, Vec<usize>)>,
}

/// What a rank's exchanges of one domain cost.
#[derive(Clone, Copy, Debug, Default)]
struct ExchangeStats {
    calls: u64,
    /// MPI collectives of every kind this exchange made (its force exchanges count 1 or 2).
    collectives: u64,
    sent: u64,
    received: u64,
    seconds: f64,
    /// Values received in rebalancing moves and snapshot pieces' state.
    moved: u64,
    /// Values received in state gathers (owner-computes, before a row, snapshot or
    /// checkpoint) and their number.
    gathered: u64,
    gathers: u64,
}

/// Held around every MPI call of the exchanges (all domains' alike): at thread level
/// Serialized no two MPI calls may run at once, and two parts' domains could otherwise call
/// from two threads.
static MPI_CALLS: Mutex<()> = Mutex::new(());

// SAFETY: MPI runs at thread level Serialized (checked in `run`): calls may come from any
// thread as long as no two are concurrent. Every call of an exchange is made holding
// `MPI_CALLS` (and the communicator handle is only used under its `Inner` mutex); the calls
// outside the exchanges (`run`, `report`, aborts) are made on the main thread while no force
// evaluation runs.
unsafe impl Send for Inner {}

/// The MPI counts and displacements of a varcount collective whose parts have `lens` values,
/// and their total; `too_many` is the message if one does not fit an MPI count.
fn counts_and_displs(lens: &[usize], too_many: &str) -> (Vec<Count>, Vec<Count>, usize) {
    let count = |n: usize| Count::try_from(n).expect(too_many);
    let mut displs = Vec::with_capacity(lens.len());
    let mut at = 0;
    for &n in lens {
        displs.push(count(at));
        at += n;
    }
    (lens.iter().map(|&n| count(n)).collect(), displs, at)
}

/// Every rank's `mine` over `world`, concatenated in rank order: the lengths (`MPI_Allgather`),
/// then the values (`MPI_Allgatherv`; at most 2^31 − 1 in all).
fn world_all_gather(world: &SimpleCommunicator, mine: &[f64]) -> Vec<f64> {
    let _serial = MPI_CALLS.lock().unwrap_or_else(|e| e.into_inner());
    let lens = gather_lens(world, mine.len());
    gather_values(world, mine, &lens)
}

/// Every rank's length of an all-gather (`MPI_Allgather`), in rank order.
fn gather_lens(comm: &SimpleCommunicator, len: usize) -> Vec<usize> {
    let mut lens = vec![0 as Count; comm.size() as usize];
    comm.all_gather_into(
        &Count::try_from(len).expect("an all-gather of at most 2^31 - 1 values"),
        &mut lens[..],
    );
    lens.iter().map(|&n| n as usize).collect()
}

/// Every rank's `mine` (of the lengths `lens`), concatenated in rank order (`MPI_Allgatherv`).
fn gather_values(comm: &SimpleCommunicator, mine: &[f64], lens: &[usize]) -> Vec<f64> {
    let (counts, displs, at) = counts_and_displs(lens, "an all-gather of 2^31 - 1 values");
    let mut recv = vec![0.0; at];
    {
        let mut part = PartitionMut::new(&mut recv[..], &counts[..], &displs[..]);
        comm.all_gather_varcount_into(mine, &mut part);
    }
    recv
}

/// One `MPI_Alltoallv`: `pack(q, out)` appends what this rank sends rank q, `recv_len(q)` is
/// how many values it receives from q, `unpack(q, data)` takes them. Returns the values sent
/// and received (to other ranks).
fn all_to_all(
    comm: &SimpleCommunicator,
    size: usize,
    pack: &dyn Fn(usize, &mut Vec<f64>),
    recv_len: &dyn Fn(usize) -> usize,
    unpack: &mut dyn FnMut(usize, &[f64]),
) -> (u64, u64) {
    const TOO_MANY: &str = "a halo exchange moves at most 2^31 - 1 values";
    let mut send = Vec::new();
    let mut send_lens = vec![0usize; size];
    for (q, n) in send_lens.iter_mut().enumerate() {
        let before = send.len();
        pack(q, &mut send);
        *n = send.len() - before;
    }
    let recv_lens: Vec<usize> = (0..size).map(recv_len).collect();
    let (send_counts, send_displs, _) = counts_and_displs(&send_lens, TOO_MANY);
    let (recv_counts, recv_displs, total) = counts_and_displs(&recv_lens, TOO_MANY);
    let mut recv = vec![0.0; total];
    {
        let part = Partition::new(&send[..], &send_counts[..], &send_displs[..]);
        let mut rpart = PartitionMut::new(&mut recv[..], &recv_counts[..], &recv_displs[..]);
        comm.all_to_all_varcount_into(&part, &mut rpart);
    }
    for q in 0..size {
        let at = recv_displs[q] as usize;
        unpack(q, &recv[at..at + recv_lens[q]]);
    }
    (send.len() as u64, total as u64)
}

/// What the exchange of one domain sends where, a function of the chunk owners (rebuilt when
/// rebalancing moves chunks).
struct Layout {
    /// Per rank: its chunks, ascending.
    chunks: Vec<Vec<usize>>,
    /// The force values each rank sends (boundary slots and interior particles' sums), and
    /// per rank the A ℓ t_V values of its chunks sent with them: the all-gathered forces of
    /// the replicated path (`None` under owner-computes, which sends its halo instead).
    forces: Option<(ForcePlan, Vec<usize>)>,
}

impl Layout {
    fn new(
        assembly: &Assembly,
        ndof: usize,
        owners: &[u32],
        size: usize,
        tv_spans: &[Range<usize>],
        replicated: bool,
    ) -> Self {
        let chunks = chunks_by_rank(owners, size);
        let forces = replicated.then(|| {
            let tv_len: Vec<usize> = chunks
                .iter()
                .map(|cs| cs.iter().map(|&c| tv_spans[c].len()).sum())
                .collect();
            (ForcePlan::new(assembly, owners, size, ndof), tv_len)
        });
        Layout { chunks, forces }
    }

    /// Values of the largest all-gather (forces, A ℓ t_V, energy partials or chunk times, the
    /// signals).
    fn total(&self, size: usize) -> usize {
        self.forces.as_ref().map_or(0, |(plan, tv_len)| {
            (0..size).map(|r| plan.len(r)).sum::<usize>() + tv_len.iter().sum::<usize>()
        }) + self.chunks.iter().map(Vec::len).sum::<usize>() * 2
            + size
    }
}

/// [`ChunkExchange`] over MPI: one `MPI_Allgatherv` per force evaluation or stored-energy pass.
struct MpiExchange {
    rank: usize,
    size: usize,
    /// The chunk owners, which rebalancing may change ([`Owners`]).
    owners: Owners,
    /// What goes where under the current owners.
    layout: Mutex<Layout>,
    /// The domain's assembly slots, for [`Layout::new`] after a rebalance.
    assembly: Assembly,
    /// DOFs per particle.
    ndof: usize,
    /// Per chunk: its facets' A ℓ t_V in the domain's buffer (empty without a volumetric
    /// stress: [`ldpm_engine::model::Domain::chunk_tv_spans`]).
    tv_spans: Vec<Range<usize>>,
    /// This rank's signal flag.
    signal: &'static AtomicI32,
    /// Owner-computes ([`ldpm_engine::dist::owner`]): every rank's particles (ranges in the
    /// domain's numbering, fixed for the run), this rank's advance, and its exchange lists
    /// under the current chunk owners. `None`: every rank advances every particle.
    owner: Option<OwnerComputes>,
    inner: Mutex<Inner>,
}

/// The owner-computes side of an exchange.
struct OwnerComputes {
    owned: Vec<Range<usize>>,
    /// Per chunk: the particles of the tets its facets read.
    reads: Reads,
    advance: Advance,
    plan: Mutex<OwnerPlan>,
}

impl MpiExchange {
    #[allow(clippy::too_many_arguments)]
    fn new(
        world: &SimpleCommunicator,
        rank: usize,
        size: usize,
        domain: &ldpm_engine::model::Domain,
        owners: &[u32],
        order: Vec<u32>,
        rebalance: Rebalance,
        signal: &'static AtomicI32,
        owned: Option<Vec<Range<usize>>>,
    ) -> Self {
        let owner = owned.map(|owned| {
            let reads = Reads::of(domain);
            let plan = OwnerPlan::new(
                &domain.assembly,
                owners,
                &reads,
                &owned,
                domain.ndof,
                rank as u32,
            );
            OwnerComputes {
                advance: plan.advance.clone(),
                owned,
                reads,
                plan: Mutex::new(plan),
            }
        });
        let tv_spans = domain.chunk_tv_spans();
        let layout = Layout::new(
            &domain.assembly,
            domain.ndof,
            owners,
            size,
            &tv_spans,
            owner.is_none(),
        );
        let total = layout.total(size);
        // The assembly's layout without its scratch buffers (a rebalance needs only the slots).
        let assembly = domain.assembly.layout_only();
        MpiExchange {
            rank,
            size,
            owners: Owners::new(rank as u32, size, owners, order, rebalance),
            layout: Mutex::new(layout),
            assembly,
            ndof: domain.ndof,
            tv_spans,
            signal,
            owner,
            inner: Mutex::new(Inner {
                comm: world.duplicate(),
                send: Vec::with_capacity(total),
                recv: vec![0.0; total],
                counts: vec![0; size],
                displs: vec![0; size],
                stats: ExchangeStats::default(),
                fixed_lens: Vec::new(),
            }),
        }
    }
}

impl MpiExchange {
    /// One `MPI_Allgatherv` of every rank's `mine`, in rank order. The lengths first (an
    /// `MPI_Allgather`), but with `fixed = Some(kind)` only at the first call of that kind: the
    /// lengths are kept, and a later call whose own length differs panics (the others would
    /// read a wrong split). A fixed kind (the tree pieces after every pass, an interface's rows)
    /// also carries the rank's signal number: every rank agrees on the largest.
    fn gather_with_lens(&self, mine: &[f64], fixed: Option<usize>) -> Vec<f64> {
        let Some(kind) = fixed else {
            return self.gather_values_and_lens(mine, None).0;
        };
        // The signal rides along (the force exchanges of owner-computes do not all-gather):
        // agreed here, so at the same step on every rank.
        let mut with_signal = Vec::with_capacity(mine.len() + 1);
        with_signal.extend_from_slice(mine);
        with_signal.push(f64::from(self.signal.load(Ordering::SeqCst)));
        let (all, lens) = self.gather_values_and_lens(&with_signal, Some(kind));
        let mut agreed = 0;
        let mut out = Vec::with_capacity(all.len() - lens.len());
        let mut at = 0;
        for n in lens {
            out.extend_from_slice(&all[at..at + n - 1]);
            agreed = agreed.max(all[at + n - 1] as i32);
            at += n;
        }
        if agreed != 0 {
            AGREED.store(agreed, Ordering::SeqCst);
        }
        out
    }

    /// One `MPI_Allgatherv` of every rank's `mine`, in rank order, and every rank's length:
    /// the lengths first (an `MPI_Allgather`), but with `fixed = Some(kind)` only at the first
    /// call of that kind (kept; a later call whose own length differs panics).
    fn gather_values_and_lens(&self, mine: &[f64], fixed: Option<usize>) -> (Vec<f64>, Vec<usize>) {
        let _serial = MPI_CALLS.lock().unwrap_or_else(|e| e.into_inner());
        let mut guard = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        let clock = std::time::Instant::now();
        let kept = fixed.and_then(|k| guard.fixed_lens.iter().find(|f| f.0 == k).cloned());
        let lens = match kept {
            Some((kind, lens)) => {
                assert_eq!(
                    mine.len(),
                    lens[self.rank],
                    "an all-gather of kind {kind} changed its length on rank {}",
                    self.rank
                );
                lens
            }
            None => {
                let lens = gather_lens(&guard.comm, mine.len());
                guard.stats.collectives += 1;
                if let Some(k) = fixed {
                    guard.fixed_lens.push((k, lens.clone()));
                }
                lens
            }
        };
        let recv = gather_values(&guard.comm, mine, &lens);
        guard.stats.collectives += 1;
        guard.stats.sent += mine.len() as u64;
        guard.stats.received += (recv.len() - mine.len()) as u64;
        guard.stats.seconds += clock.elapsed().as_secs_f64();
        (recv, lens)
    }
}

impl ChunkExchange for MpiExchange {
    fn owns(&self, chunk: usize) -> bool {
        self.owners.owns(chunk)
    }

    fn owners(&self) -> Option<&Owners> {
        Some(&self.owners)
    }

    /// One `MPI_Alltoallv`: each rank sends the values of the chunks it gives away to their
    /// new ranks only (grouped by destination, each group in the order of `moves`), and keeps
    /// what it receives in the order of `moves`.
    fn send_chunks(&self, data: &[f64], spans: &[Range<usize>], moves: &[ChunkMove]) -> Vec<f64> {
        let _serial = MPI_CALLS.lock().unwrap_or_else(|e| e.into_inner());
        let mut guard = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        let me = self.rank as u32;
        let len = |m: &ChunkMove| spans[m.chunk as usize].len();
        const TOO_MANY: &str = "a rebalance moves at most 2^31 - 1 values";
        let mut send = Vec::with_capacity(moves.iter().filter(|m| m.from == me).map(&len).sum());
        let mut send_lens = vec![0usize; self.size];
        for (to, n) in send_lens.iter_mut().enumerate() {
            let before = send.len();
            for m in moves.iter().filter(|m| m.from == me && m.to as usize == to) {
                send.extend_from_slice(&data[spans[m.chunk as usize].clone()]);
            }
            *n = send.len() - before;
        }
        let mut recv_lens = vec![0usize; self.size];
        for m in moves.iter().filter(|m| m.to == me) {
            recv_lens[m.from as usize] += len(m);
        }
        let (send_counts, send_displs, _) = counts_and_displs(&send_lens, TOO_MANY);
        let (recv_counts, recv_displs, total) = counts_and_displs(&recv_lens, TOO_MANY);
        let mut recv = vec![0.0; total];
        {
            let part = Partition::new(&send[..], &send_counts[..], &send_displs[..]);
            let mut rpart = PartitionMut::new(&mut recv[..], &recv_counts[..], &recv_displs[..]);
            guard.comm.all_to_all_varcount_into(&part, &mut rpart);
        }
        guard.stats.moved += total as u64;
        guard.stats.collectives += 1;
        // Each source's values arrive in the order of `moves`: read them back in that order.
        let mut pos: Vec<usize> = recv_displs.iter().map(|&d| d as usize).collect();
        let mut out = Vec::with_capacity(total);
        for m in moves.iter().filter(|m| m.to == me) {
            let p = &mut pos[m.from as usize];
            out.extend_from_slice(&recv[*p..*p + len(m)]);
            *p += len(m);
        }
        out
    }

    fn commit_moves(&self) {
        let Some(owners) = self.owners.commit() else {
            return;
        };
        let layout = Layout::new(
            &self.assembly,
            self.ndof,
            &owners,
            self.size,
            &self.tv_spans,
            self.owner.is_none(),
        );
        let total = layout.total(self.size);
        let mut inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        if inner.recv.len() < total {
            inner.recv.resize(total, 0.0);
        }
        let extra = total.saturating_sub(inner.send.capacity());
        inner.send.reserve(extra);
        *self.layout.lock().unwrap_or_else(|e| e.into_inner()) = layout;
        if let Some(o) = &self.owner {
            *o.plan.lock().unwrap_or_else(|e| e.into_inner()) = OwnerPlan::new(
                &self.assembly,
                &owners,
                &o.reads,
                &o.owned,
                self.ndof,
                self.rank as u32,
            );
        }
    }

    fn exchange(
        &self,
        slot_forces: Option<&mut [f64]>,
        facet_tv: &mut [f64],
        energy: &mut [f64],
        with_energy: bool,
    ) {
        let _serial = MPI_CALLS.lock().unwrap_or_else(|e| e.into_inner());
        let mut guard = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        let layout = self.layout.lock().unwrap_or_else(|e| e.into_inner());
        let Layout {
            chunks,
            forces: all_gathered,
        } = &*layout;
        // The all-gathered forces of the replicated path (read only when there are some).
        let none = (ForcePlan::default(), Vec::new());
        let (plan, tv_len) = all_gathered
            .as_ref()
            .map_or((&none.0, &none.1), |(p, t)| (p, t));
        let Inner {
            comm,
            send,
            recv,
            counts,
            displs,
            stats,
            ..
        } = &mut *guard;
        let clock = std::time::Instant::now();
        let mut slot_forces = slot_forces;
        if let (Some(o), Some(sf)) = (&self.owner, slot_forces.as_deref_mut()) {
            // Owner-computes: the slots of this rank's chunks on the particles others
            // advance go to those ranks only.
            let plan = o.plan.lock().unwrap_or_else(|e| e.into_inner());
            // With them, the A ℓ t_V of the facets of the tets at those particles.
            let mut packed: Vec<Vec<f64>> = vec![Vec::new(); self.size];
            for (q, out) in packed.iter_mut().enumerate() {
                plan.pack_slots(q, sf, out);
                plan.pack_tv(q, facet_tv, out);
            }
            let (sent, received) = all_to_all(
                comm,
                self.size,
                &|q, out| out.extend_from_slice(&packed[q]),
                &|q| plan.recv_slots[q].len() * plan.ndof + plan.recv_tv[q].len(),
                &mut |q, data| {
                    let (slots, tv) = data.split_at(plan.recv_slots[q].len() * plan.ndof);
                    plan.unpack_slots(q, slots, sf);
                    plan.unpack_tv(q, tv, facet_tv);
                },
            );
            stats.collectives += 1;
            stats.sent += sent;
            stats.received += received;
        }
        // What the all-gather below carries: every chunk's slot forces unless owner-computes
        // sent them above.
        let forces = slot_forces.is_some() && all_gathered.is_some();
        let evaluation = slot_forces.is_some();
        // The A ℓ t_V of the facets with a volumetric stress ride with the forces.
        let tv = forces && !facet_tv.is_empty();
        // Every so many force evaluations the chunk times ride along too (rebalancing).
        let times = evaluation && self.owners.due();
        if self.owner.is_some() && !forces && !with_energy && !times {
            // Owner-computes with nothing more to all-gather: the signal rides with the next
            // tree pieces' all-gather instead ([`MpiExchange::gather_with_lens`]).
            stats.calls += 1;
            stats.seconds += clock.elapsed().as_secs_f64();
            return;
        }
        send.clear();
        let mine = &chunks[self.rank];
        if let Some(sf) = slot_forces.as_deref().filter(|_| forces) {
            plan.pack(self.rank, sf, send);
        }
        if tv {
            for &c in mine {
                send.extend_from_slice(&facet_tv[self.tv_spans[c].clone()]);
            }
        }
        if with_energy {
            send.extend(mine.iter().map(|&c| energy[c]));
        }
        if times {
            // Nanoseconds, exact in an f64 below 2^53 ns (104 days).
            send.extend(self.owners.take_times().into_iter().map(|n| n as f64));
        }
        send.push(f64::from(self.signal.load(Ordering::SeqCst)));
        let mut at = 0;
        for (r, cs) in chunks.iter().enumerate() {
            let n = if forces { plan.len(r) } else { 0 }
                + if tv { tv_len[r] } else { 0 }
                + if with_energy { cs.len() } else { 0 }
                + if times { cs.len() } else { 0 }
                + 1;
            counts[r] = Count::try_from(n).expect("an exchange sends at most 2^31 - 1 values");
            displs[r] = Count::try_from(at).expect("an exchange moves at most 2^31 - 1 values");
            at += n;
        }
        {
            let mut part = PartitionMut::new(&mut recv[..at], &counts[..], &displs[..]);
            comm.all_gather_varcount_into(&send[..], &mut part);
        }
        let mut agreed = 0;
        let mut nanos = vec![0u64; if times { self.owners.len() } else { 0 }];
        for (r, cs) in chunks.iter().enumerate() {
            let mut pos = displs[r] as usize;
            if times {
                // Every rank's times, its own included, for the same decision everywhere.
                let t0 = pos + counts[r] as usize - 1 - cs.len();
                for (k, &c) in cs.iter().enumerate() {
                    nanos[c] = recv[t0 + k] as u64;
                }
            }
            if r != self.rank {
                if let Some(sf) = slot_forces.as_deref_mut().filter(|_| forces) {
                    let n = plan.len(r);
                    plan.unpack(r, &recv[pos..pos + n], sf);
                    pos += n;
                }
                if tv {
                    for &c in cs {
                        let span = self.tv_spans[c].clone();
                        let n = span.len();
                        facet_tv[span].copy_from_slice(&recv[pos..pos + n]);
                        pos += n;
                    }
                }
                if with_energy {
                    for &c in cs {
                        energy[c] = recv[pos];
                        pos += 1;
                    }
                }
                if times {
                    pos += cs.len();
                }
            } else {
                pos += counts[r] as usize - 1;
            }
            agreed = agreed.max(recv[pos] as i32);
        }
        if agreed != 0 {
            AGREED.store(agreed, Ordering::SeqCst);
        }
        if times {
            self.owners.decide(&nanos);
        }
        stats.calls += 1;
        stats.collectives += 1;
        stats.sent += send.len() as u64;
        stats.received += (at - send.len()) as u64;
        stats.seconds += clock.elapsed().as_secs_f64();
    }

    fn advance(&self) -> Option<&Advance> {
        self.owner.as_ref().map(|o| &o.advance)
    }

    /// One `MPI_Alltoallv` of the u, θ of the halos.
    fn halo(&self, u: &mut [f64]) {
        let o = self
            .owner
            .as_ref()
            .expect("a halo exchange of owner-computes");
        let _serial = MPI_CALLS.lock().unwrap_or_else(|e| e.into_inner());
        let mut guard = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        let plan = o.plan.lock().unwrap_or_else(|e| e.into_inner());
        let clock = std::time::Instant::now();
        let Inner { comm, stats, .. } = &mut *guard;
        // Packed first: the values received go into the same array.
        let mut packed: Vec<Vec<f64>> = vec![Vec::new(); self.size];
        for (q, out) in packed.iter_mut().enumerate() {
            plan.pack_u(q, u, out);
        }
        let (sent, received) = all_to_all(
            comm,
            self.size,
            &|q, out| out.extend_from_slice(&packed[q]),
            &|q| plan.recv_u[q].len() * plan.ndof,
            &mut |q, data| plan.unpack_u(q, data, u),
        );
        stats.collectives += 1;
        stats.sent += sent;
        stats.received += received;
        stats.seconds += clock.elapsed().as_secs_f64();
    }

    /// One `MPI_Allgatherv` (the lengths first).
    fn all_gather(&self, mine: &[f64]) -> Vec<f64> {
        self.gather_with_lens(mine, None)
    }

    /// One `MPI_Allgatherv`; the lengths of a `kind` are exchanged at its first call only
    /// (every rank checks at every call that its own length has not changed).
    fn all_gather_fixed(&self, mine: &[f64], kind: usize) -> Vec<f64> {
        self.gather_with_lens(mine, Some(kind))
    }

    /// One `MPI_Allgatherv` (`to_root`: `MPI_Gatherv` to rank 0) of every rank's owned DOFs
    /// of all `arrays`, or with `only`, of its DOFs among `only` (a contiguous run of it per
    /// rank: the owned ranges tile the DOFs in rank order).
    fn gather_owned(&self, arrays: &mut [&mut [f64]], only: Option<&[u32]>, to_root: bool) {
        let o = self
            .owner
            .as_ref()
            .expect("a state gather of owner-computes");
        let _serial = MPI_CALLS.lock().unwrap_or_else(|e| e.into_inner());
        let mut guard = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        let nd = self.ndof;
        // Per rank: the DOFs it sends, in order (a run of `only`, or its owned range).
        let runs: Vec<Vec<usize>> = o
            .owned
            .iter()
            .map(|r| {
                let (a, b) = (r.start * nd, r.end * nd);
                match only {
                    Some(only) => {
                        let i = only.partition_point(|&d| (d as usize) < a);
                        let j = only.partition_point(|&d| (d as usize) < b);
                        only[i..j].iter().map(|&d| d as usize).collect()
                    }
                    None => (a..b).collect(),
                }
            })
            .collect();
        let send: Vec<f64> = arrays
            .iter()
            .flat_map(|a| runs[self.rank].iter().map(|&d| a[d]))
            .collect();
        let lens: Vec<usize> = runs.iter().map(|r| r.len() * arrays.len()).collect();
        let (counts, displs, at) = counts_and_displs(&lens, "a state gather of 2^31 - 1 values");
        let root = guard.comm.process_at_rank(0);
        if to_root && self.rank != 0 {
            root.gather_varcount_into(&send[..]);
            return;
        }
        let mut recv = vec![0.0; at];
        {
            let mut part = PartitionMut::new(&mut recv[..], &counts[..], &displs[..]);
            if to_root {
                root.gather_varcount_into_root(&send[..], &mut part);
            } else {
                guard.comm.all_gather_varcount_into(&send[..], &mut part);
            }
        }
        for (r, run) in runs.iter().enumerate() {
            let mut pos = displs[r] as usize;
            for a in arrays.iter_mut() {
                for &d in run {
                    a[d] = recv[pos];
                    pos += 1;
                }
            }
        }
        guard.stats.gathered += (at - send.len()) as u64;
        guard.stats.gathers += 1;
        guard.stats.collectives += 1;
    }

    /// One `MPI_Gatherv` to rank 0 of every rank's chunks' values, in rank order, each rank's
    /// chunks ascending (a fixed order); then every chunk's span of rank 0's `data` is its
    /// owner's (only rank 0 writes the checkpoint, so only it receives).
    fn gather_chunks(&self, data: &mut [f64], spans: &[Range<usize>]) {
        let _serial = MPI_CALLS.lock().unwrap_or_else(|e| e.into_inner());
        let mut guard = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        guard.stats.collectives += 1;
        let layout = self.layout.lock().unwrap_or_else(|e| e.into_inner());
        let chunks = &layout.chunks;
        let mine = &chunks[self.rank];
        let send: Vec<f64> = mine
            .iter()
            .flat_map(|&c| data[spans[c].clone()].iter().copied())
            .collect();
        let lens: Vec<usize> = chunks
            .iter()
            .map(|cs| cs.iter().map(|&c| spans[c].len()).sum())
            .collect();
        let (counts, displs, at) = counts_and_displs(
            &lens,
            "a checkpoint gathers at most 2^31 - 1 values of a domain",
        );
        let root = guard.comm.process_at_rank(0);
        if self.rank != 0 {
            root.gather_varcount_into(&send[..]);
            return;
        }
        let mut recv = vec![0.0; at];
        {
            let mut part = PartitionMut::new(&mut recv[..], &counts[..], &displs[..]);
            root.gather_varcount_into_root(&send[..], &mut part);
        }
        for (r, cs) in chunks.iter().enumerate() {
            if r == self.rank {
                continue;
            }
            let mut pos = displs[r] as usize;
            for &c in cs {
                let n = spans[c].len();
                data[spans[c].clone()].copy_from_slice(&recv[pos..pos + n]);
                pos += n;
            }
        }
    }
}
