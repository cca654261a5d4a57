fn main() {
    std::process::exit(flutterlab::cli::main());
}
