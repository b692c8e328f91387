//! `ldpm`: the command-line front end, with every plugin of this workspace. The whole CLI is
//! [`ldpm::cli::main`]; a researcher's own binary calls the same function (README, "Write your
//! own plugin").

fn main() -> std::process::ExitCode {
    ldpm::cli::main()
}
