//! The `shes` command: a thin wrapper that prints the error chain and exits
//! non-zero on failure (130 after a Ctrl-C'd training run).

fn main() -> std::process::ExitCode {
    match shes::cli::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) if err.is::<shes::cli::Interrupted>() => std::process::ExitCode::from(130),
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
