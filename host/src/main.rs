//! The `drcc` command-line tool.
fn main() {}
