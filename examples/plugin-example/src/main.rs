// The whole ldpm CLI, with every built-in plugin and this crate's material.
use ldpm_plugin_example as _; // links the plugin, so its registration line takes effect

fn main() -> std::process::ExitCode {
    ldpm::cli::main()
}
