//! `ldpm`: the command-line front end. Thin: every command is a function of the `ldpm` library.

mod bench;
mod cmd_facet;

use clap::{Parser, Subcommand};
use ldpm::{check_text, list_text, prepare, registry, run_file, summary_text};
use ldpm_engine::exec::Exec;
use ldpm_engine::run::{RunOptions, Status};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "ldpm",
    version,
    about = "Explicit dynamics of Lattice Discrete Particle Models with multi-time-step integration"
)]
struct Cli {
    /// Worker threads for force assembly (default: all cores). Results are the same bits for any count.
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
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
    Facet(cmd_facet::FacetArgs),
    /// Run a scene with several integrators; score each by error against a reference and run time.
    Compare(ldpm::compare::CompareArgs),
    /// Measure facet updates per second of the force kernels and their thread scaling.
    Bench(bench::BenchArgs),
}

#[global_allocator]
static ALLOC: bench::CountingAlloc = bench::CountingAlloc;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let exec = match cli.threads {
        Some(n) => match Exec::with_threads(n) {
            Ok(e) => e,
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        },
        None => Exec::Current,
    };
    let cmd = cli.cmd;
    exec.install(|| dispatch(cmd, &exec))
}

fn dispatch(cmd: Cmd, exec: &Exec) -> ExitCode {
    let reg = match registry() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: plugin registry: {e}");
            return ExitCode::from(2);
        }
    };
    match cmd {
        Cmd::Bench(args) => match bench::run(&args, &reg) {
            Ok(_) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(1)
            }
        },
        Cmd::Mesh { scene, out } => {
            let stem = scene
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let out = out.unwrap_or_else(|| PathBuf::from("out").join(stem).join("mesh"));
            match ldpm::mesh_command(&scene, &reg, &out) {
                Ok(text) => {
                    print!("{text}");
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Cmd::Facet(a) => match cmd_facet::run(&a, &reg) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        },
        Cmd::Compare(args) => match ldpm::compare::command(&args, &reg, exec) {
            Ok(text) => {
                print!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(1)
            }
        },
        Cmd::List => {
            print!("{}", list_text(&reg));
            ExitCode::SUCCESS
        }
        Cmd::Check { scene } => match prepare(&scene, &reg, exec) {
            Ok(p) => {
                print!("{}", check_text(&p));
                if p.refusal().is_some() {
                    eprintln!(
                        "error: ldpm run would refuse this scene: {}",
                        p.problems.join("; ")
                    );
                    ExitCode::from(1)
                } else {
                    ExitCode::SUCCESS
                }
            }
            Err((_, msg)) => {
                eprintln!("error: {msg}");
                ExitCode::from(1)
            }
        },
        Cmd::Run {
            scene,
            summary,
            out,
        } => {
            let opts = RunOptions {
                out_dir: out,
                progress: true,
                ..Default::default()
            };
            let s = run_file(&scene, &reg, &opts, exec);
            if let Some(path) = summary {
                let text = serde_json::to_string_pretty(&s).expect("summary serialises");
                if let Err(e) = std::fs::write(&path, text) {
                    eprintln!("error: {}: cannot write summary: {e}", path.display());
                }
            }
            if s.status == Status::Completed {
                print!("{}", summary_text(&s));
                ExitCode::SUCCESS
            } else {
                eprint!("{}", summary_text(&s));
                ExitCode::from(1)
            }
        }
    }
}
