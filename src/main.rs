//! The `shes` command: a thin wrapper that prints the error chain and exits
//! non-zero on failure.

fn main() -> std::process::ExitCode {
    match shes::cli::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
