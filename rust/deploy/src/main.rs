//! The `quadgain` command-line tool.

fn main() {
    println!("quadgain {}", env!("CARGO_PKG_VERSION"));
}
