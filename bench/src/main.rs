//! `ldpm-bench`: the benchmark harness of ldpm as its own program, so that the product binary
//! `ldpm` carries neither the harness nor the counting global allocator. Takes the arguments
//! `ldpm bench` took; the registry is every plugin linked into `ldpm`.

use clap::Parser;
use std::process::ExitCode;

/// Counts every heap allocation of this program, so the harness can report the allocations
/// made inside its timed loops.
#[global_allocator]
static ALLOC: ldpm_bench::CountingAlloc = ldpm_bench::CountingAlloc;

#[derive(Parser)]
#[command(
    name = "ldpm-bench",
    version,
    about = "Measure facet updates per second of the ldpm force kernels, their thread scaling and the multi-time-step speedup"
)]
struct Cli {
    #[command(flatten)]
    args: ldpm_bench::BenchArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let reg = match ldpm::registry() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: plugin registry: {e}");
            return ExitCode::from(2);
        }
    };
    match ldpm_bench::run(&cli.args, &reg) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
