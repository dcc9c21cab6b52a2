fn main() {
    eprintln!("patina: not yet implemented");
    std::process::exit(1);
}
