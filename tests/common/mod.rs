//! Shared test support of the runtime's integration tests.

mod alloc;

pub use alloc::{Counting, counted};
