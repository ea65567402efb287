fn main() -> std::process::ExitCode {
    quadswarm_orchestrator::cli::main()
}
