//! The whole `ldpm` command line as a library function, [`main`].
//!
//! The product binary's `main.rs` is one call to it, and so is the `main.rs` of a researcher's
//! own crate: a program that depends on `ldpm` and links its own plugin crate (`use my_plugin
//! as _;`) gets every command with that plugin registered, because the registry is built from
//! every plugin linked into the program ([`crate::registry`]). See the README, "Write your own
//! plugin", and `examples/plugin-example`.
//!
//! Exit codes: 0 success; 1 a command failed (bad scene, refused scene, failed run, I/O);
//! 2 the program could not start (thread count, plugin registry) or `ldpm facet` failed; clap's
//! own usage errors exit with 2 as well; 128 + the signal number (130 SIGINT, 143 SIGTERM) a run
//! interrupted at a step boundary (status `interrupted`: outputs flushed, summary written, a
//! checkpoint to continue from with `ldpm run SCENE --restart FILE`). A second SIGINT or
//! SIGTERM during a run kills the process at once.

pub mod facet;

use crate::{check_text, list_text, prepare, run_file, summary_text};
use anyhow::Context as _;
use clap::{Parser, Subcommand};
use ldpm_engine::exec::Exec;
use ldpm_engine::registry::Registry;
use ldpm_engine::run::{RunOptions, Status};
use std::ffi::OsString;
use std::fmt::{Debug, Display};
use std::path::PathBuf;
use std::process::ExitCode;

/// The command line of `ldpm`.
#[derive(Parser, Debug)]
#[command(
    name = "ldpm",
    version,
    about = "Explicit dynamics of Lattice Discrete Particle Models with multi-time-step integration"
)]
pub struct Cli {
    /// Worker threads for force assembly (default: all cores). Results are the same bits for any count.
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// Memory limit for a scene's mesh and run, in bytes or with a unit: 8G, 500M, 1.5G
    /// (K, M, G, T are powers of 1024). A scene whose estimate is above it is refused before
    /// its mesh is built. Default: half of the machine's physical memory.
    #[arg(long, global = true, value_name = "SIZE", value_parser = parse_memory)]
    pub max_memory: Option<u64>,
    /// The command.
    #[command(subcommand)]
    pub cmd: Cmd,
}

/// The commands of `ldpm`.
#[derive(Subcommand, Debug)]
pub enum Cmd {
    /// Run a scene: writes the history, snapshots and (with --summary) a JSON summary.
    Run {
        /// Scene file (.ron).
        scene: PathBuf,
        /// Write the JSON run summary here.
        #[arg(long)]
        summary: Option<PathBuf>,
        /// Output folder (default: the scene's output.dir, else out/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue from this checkpoint (written by output.checkpoint_every or by an
        /// interrupted run): history.csv and the snapshots are continued. The scene must be
        /// the one the checkpoint was written from (outputs, health and title may change).
        #[arg(long)]
        restart: Option<PathBuf>,
        /// End the run after this macro step as an interrupted one, with a checkpoint to
        /// continue from (as a signal would): for batch jobs with a time limit, and tests.
        #[arg(long, value_name = "STEP")]
        stop_after: Option<u64>,
        /// Print where the time loop's wall time went (forces per part, explicit stages, the
        /// interface, ledger, monitors, history, snapshots, checkpoints, other); the summary
        /// JSON always has it as `time_breakdown` [s].
        #[arg(long)]
        profile: bool,
        /// A distributed run (mpirun, feature `mpi`): every this many macro steps the ranks
        /// compare the measured times of their assembly chunks; when the imbalance was above
        /// 5 % at two such decisions in a row and a new cut (bisection of each part's chunks
        /// by their times) lowers it by 2.5 points and saves, over the macro steps left, more
        /// than moving costs (about 30 evaluations of a moved chunk), chunks move between ranks
        /// (the results stay the same bits). 0: never. Ignored by a one-process run.
        #[arg(long, value_name = "STEPS", default_value_t = 5)]
        rebalance_every: u64,
    },
    /// Check a scene without running it: what will be built, stable steps, memory.
    Check {
        /// Scene file (.ron).
        scene: PathBuf,
    },
    /// List every registered plugin with its parameters.
    List,
    /// Build a scene's mesh, write it (ldpm format and VTU) and print its statistics.
    Mesh {
        /// Scene file (.ron).
        scene: PathBuf,
        /// Output folder (default: out/<scene name>/mesh).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Drive one facet along a strain path: stress-strain curve, peak stress, dissipated energy.
    Facet(facet::FacetArgs),
    /// Run a scene with several integrators; score each by error against a reference and run time.
    Compare(crate::compare::CompareArgs),
    /// Plot a run's history (SVG): force-displacement, energies, monitors, or --y against --x.
    Plot(crate::plot::PlotArgs),
}

/// A command that did not succeed: what went wrong and the process exit code.
#[derive(Debug)]
pub struct Failure {
    /// What went wrong, printed as `error: {error:#}` (with its context); `None` when the
    /// command has already reported on stderr (a failed run prints its summary there).
    pub error: Option<anyhow::Error>,
    /// Exit code of the process (1 or 2).
    pub code: u8,
}

impl Failure {
    /// A failure with `message` and exit `code`.
    pub fn new(message: impl Display + Debug + Send + Sync + 'static, code: u8) -> Self {
        Failure {
            error: Some(anyhow::Error::msg(message)),
            code,
        }
    }
}

/// Turn the error of a command (a `String` or a typed error) into a [`Failure`] with an exit code.
trait ExitWith<T> {
    fn exit_with(self, code: u8) -> Result<T, Failure>;
}

impl<T, E: Display + Debug + Send + Sync + 'static> ExitWith<T> for Result<T, E> {
    fn exit_with(self, code: u8) -> Result<T, Failure> {
        // `msg` keeps the error's own text (not its `source` chain): messages stay as they are.
        self.map_err(|e| Failure::new(e, code))
    }
}

/// The `ldpm` program: parse the process arguments, build the registry of every plugin linked
/// into this program, run the command; print its output and any error; return the exit code.
pub fn main() -> ExitCode {
    main_from(std::env::args_os())
}

/// [`main`] with the given arguments (the first is the program name).
pub fn main_from<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = Cli::parse_from(args);
    apply_memory(&cli);
    let started = start(&cli);
    match started.and_then(|(reg, exec)| exec.install(|| execute(cli.cmd, &reg, &exec))) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => report(f),
    }
}

/// [`main`] with a registry built by the caller (e.g. [`crate::registry`] plus plugins added
/// with `Registry::add`) instead of every plugin linked in.
pub fn main_with_registry(reg: &Registry) -> ExitCode {
    main_with_registry_from(reg, std::env::args_os())
}

/// [`main_with_registry`] with the given arguments (the first is the program name).
pub fn main_with_registry_from<I, T>(reg: &Registry, args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = Cli::parse_from(args);
    apply_memory(&cli);
    match exec_for(cli.threads).and_then(|exec| exec.install(|| execute(cli.cmd, reg, &exec))) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => report(f),
    }
}

/// `--max-memory`'s value in bytes ([`ldpm_engine::budget::parse_size`]).
fn parse_memory(s: &str) -> Result<u64, String> {
    ldpm_engine::budget::parse_size(s)
}

/// Apply `--max-memory` to the process ([`ldpm_engine::budget::set_limit`]).
fn apply_memory(cli: &Cli) {
    if let Some(b) = cli.max_memory {
        ldpm_engine::budget::set_limit(b);
    }
}

fn report(f: Failure) -> ExitCode {
    if let Some(e) = f.error {
        eprintln!("error: {e:#}");
    }
    ExitCode::from(f.code)
}

/// Build the registry of every linked plugin and the thread pool.
fn start(cli: &Cli) -> Result<(Registry, Exec), Failure> {
    let exec = exec_for(cli.threads)?;
    let reg = crate::registry()
        .map_err(anyhow::Error::msg)
        .context("plugin registry")
        .map_err(|e| Failure {
            error: Some(e),
            code: 2,
        })?;
    Ok((reg, exec))
}

/// The thread pool of `--threads N` (the global pool without it).
fn exec_for(threads: Option<usize>) -> Result<Exec, Failure> {
    match threads {
        Some(n) => Exec::with_threads(n).map_err(|e| Failure {
            error: Some(e.into()),
            code: 2,
        }),
        None => Ok(Exec::Current),
    }
}

/// Run one command with `reg` on `exec`'s threads: its output on stdout, its report of a
/// failed run on stderr.
pub fn execute(cmd: Cmd, reg: &Registry, exec: &Exec) -> Result<(), Failure> {
    match cmd {
        Cmd::Mesh { scene, out } => {
            let stem = scene
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let out = out.unwrap_or_else(|| PathBuf::from("out").join(stem).join("mesh"));
            let text = crate::mesh_command(&scene, reg, &out).exit_with(1)?;
            print!("{text}");
        }
        Cmd::Facet(a) => facet::run(&a, reg).exit_with(2)?,
        Cmd::Compare(args) => {
            let text = crate::compare::command(&args, reg, exec).exit_with(1)?;
            print!("{text}");
        }
        Cmd::Plot(args) => {
            let text = crate::plot::command(&args).exit_with(1)?;
            print!("{text}");
        }
        Cmd::List => print!("{}", list_text(reg)),
        Cmd::Check { scene } => {
            let p = prepare(&scene, reg, exec)
                .map_err(|(_, msg)| msg)
                .exit_with(1)?;
            print!("{}", check_text(&p));
            if p.refusal().is_some() {
                return Err(Failure::new(
                    format!(
                        "ldpm run would refuse this scene: {}",
                        p.problems.join("; ")
                    ),
                    1,
                ));
            }
        }
        Cmd::Run {
            scene,
            summary,
            out,
            restart,
            profile,
            stop_after,
            rebalance_every,
        } => {
            // Under mpirun with several ranks (feature `mpi`): the distributed run.
            #[cfg(feature = "mpi")]
            if crate::distributed::launched() {
                let args = crate::distributed::RunArgs {
                    scene: scene.clone(),
                    summary: summary.clone(),
                    out: out.clone(),
                    restart: restart.clone(),
                    profile,
                    stop_after,
                    rebalance_every,
                };
                if let Some(r) = crate::distributed::run(&args, reg, exec) {
                    return r;
                }
            }
            #[cfg(not(feature = "mpi"))]
            let _ = rebalance_every;
            // SIGINT/SIGTERM end the run at the next step boundary (status `interrupted`).
            let interrupt = ldpm_engine::run::signals::install().exit_with(2)?;
            let opts = RunOptions {
                out_dir: out,
                progress: true,
                restart,
                interrupt: Some(interrupt),
                stop_after,
                // The domains hold their own copies of the facets: the model's go once the
                // outputs are open (1.3 GB of the 10^5-particle box).
                release_model_facets: true,
                ..Default::default()
            };
            let s = run_file(&scene, reg, &opts, exec);
            for note in &s.notes {
                eprintln!("note: {note}");
            }
            if let Some(path) = summary {
                let text = serde_json::to_string_pretty(&s).expect("summary serialises");
                if let Err(e) = ldpm_engine::output::write_atomic(&path, text.as_bytes()) {
                    // A summary that was asked for and not written fails the run.
                    eprint!("{}", summary_text(&s));
                    return Err(Failure::new(format!("summary not written: {e}"), 1));
                }
            }
            if s.status != Status::Completed {
                eprint!("{}", summary_text(&s));
                let code = match s.status {
                    Status::Interrupted => u8::try_from(128 + s.signal).unwrap_or(1),
                    _ => 1,
                };
                if profile {
                    eprint!("{}", s.time_breakdown.text());
                }
                return Err(Failure { error: None, code });
            }
            print!("{}", summary_text(&s));
            if profile {
                print!("{}", s.time_breakdown.text());
            }
        }
    }
    Ok(())
}
