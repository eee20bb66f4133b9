//! The robot process (see the processes issue; not yet implemented).
fn main() {}
