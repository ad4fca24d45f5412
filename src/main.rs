fn main() {
    std::process::exit(sphlab::cli::main());
}
