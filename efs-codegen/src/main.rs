//! The `efs-codegen` command line.

fn main() {}
