fn main() -> std::process::ExitCode {
    spheroid::cli::main()
}
