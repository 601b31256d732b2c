//! The `shes` command: a thin wrapper that prints the error chain and exits
//! non-zero on failure (130 after a Ctrl-C'd training run, 143 after
//! SIGTERM).

fn main() -> std::process::ExitCode {
    match shes::app::cli::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) if err.is::<shes::app::cli::Interrupted>() => {
            let code = err
                .downcast_ref::<shes::app::cli::Interrupted>()
                .map_or(130, |i| i.exit_code);
            std::process::ExitCode::from(code)
        }
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
