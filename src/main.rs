//! `kinecal`: the thin command-line front of the library (see [`cli`]).

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
