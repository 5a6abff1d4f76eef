//! flexmb-core: what a generated scene needs at run time, without the standard library.
//!
//! `#![no_std]` unless the default feature `std` is on (the runtime and the command line turn it
//! on; an embedded build turns it off with `default-features = false`). Nothing here allocates:
//! every size is a const generic of fixed arrays.
//!
//! - [`math`]: the functions the generated code calls (`sin`, `cos`, ...): the platform's libm with
//!   `std`, the `libm` crate without;
//! - [`linalg`]: the packed Cholesky solve of a projected mass matrix (the loop form, for scenes
//!   too large for the straight-line LDL^T the generator emits) and the pivoted LU, over slices
//!   of a run-time size (the runtime's implicit integrators) and on a fixed matrix (for the
//!   Newton iterations of [`fixed_step`]);
//! - [`fixed_step`]: classical RK4 (on `[f64; N]`, and on any slice state with the caller's work
//!   vectors, which the runtime's RK4 calls) and the L-stable two-stage SDIRK of order 2 on
//!   `[f64; N]`.

#![cfg_attr(not(feature = "std"), no_std)]

// The unit tests use `Vec` and `println!` in either configuration (`cargo test -p flexmb-core
// --no-default-features` tests the `libm` path).
#[cfg(all(test, not(feature = "std")))]
extern crate std;

pub mod fixed_step;
pub mod linalg;
pub mod math;
