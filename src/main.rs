//! The `orrery` binary: parses the command line and runs it
//! ([`orrery::cli`]); a failure prints its message and exits with its
//! status (0 success, 1 over tolerance, 2 bad input, 3 no usable Vulkan
//! device or another failure of the machine).

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    orrery::gpu::keep_freed_memory();
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn"))
        .format_timestamp(None)
        .init();
    let cli = orrery::cli::Cli::parse();
    match orrery::cli::run(cli) {
        Ok(code) => code,
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            ExitCode::from(f.status)
        }
    }
}
