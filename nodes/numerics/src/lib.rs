//! The numerics a seed or a statistic depends on, in one crate every other one may build on
//! without taking a world or a network with it: the random generators ([`rng`]), so a seed
//! names the same world, net and minibatch order in every version, and the special functions
//! ([`special`]) that the changepoint detectors and the report's statistics share, so both use
//! one implementation to the last bit.
#![warn(missing_docs)]

pub mod rng;
pub mod special;
