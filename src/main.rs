//! The `shes` command: a thin wrapper that prints the error chain and exits
//! non-zero on failure (130 after a Ctrl-C'd training run, 143 after
//! SIGTERM).

/// The reader of stdout went away (`shes eval | head`): what a shell
/// reports as 141, SIGPIPE's status, with nothing to say.
fn closed_stdout(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn main() -> std::process::ExitCode {
    match shes::app::cli::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) if err.is::<shes::app::cli::Interrupted>() => {
            let code = err
                .downcast_ref::<shes::app::cli::Interrupted>()
                .map_or(130, |i| i.exit_code);
            std::process::ExitCode::from(code)
        }
        Err(err) if closed_stdout(&err) => std::process::ExitCode::from(141),
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
