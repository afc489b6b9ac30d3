//! Small dense and banded linear algebra for the structural matrices.
//!
//! The rotor matrices are assembled dense (a few hundred DOF at most) and
//! converted to band storage for time stepping: with nodes ordered along Z the
//! half-bandwidth stays near 15 for the reference rig, so a step costs a few
//! thousand multiply-adds instead of the n^2 of a dense solve.

mod banded;
mod cexp;
mod dense;
mod dot;

pub use banded::{BandLu, BandMatrix, avx2};
pub use cexp::{avx2_fma, cexp_scaled};
pub use dense::Dense;
pub use dot::{dot, dots};
