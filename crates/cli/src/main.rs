//! The `smarod` command line.
fn main() {
    println!("smarod {}", env!("CARGO_PKG_VERSION"));
}
