//! Random and quasi-random numbers, warps to sampling domains, discrete distributions, and the
//! chi-square harness every sampling routine is tested with.

pub mod chi2;
pub mod distribution;
pub mod halton;
pub mod rng;
pub mod sobol;
pub mod warp;

pub use distribution::{AliasTable, Distribution1D, Distribution2D};
pub use rng::Pcg32;
pub use sobol::{Sampler, SamplerKind};
