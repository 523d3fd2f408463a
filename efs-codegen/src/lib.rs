//! Code generation from validated policies: lowering and the Rust, C and Python backends.
#![warn(missing_docs)]
