//! The `spheroid` command-line program; the simulator is the library
//! `spheroid`, and this binary holds everything of the command line (clap,
//! the progress bar, anyhow) in its module [`cli`].

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
