//! Streaming statistics shared by the campaign tool and the verification suite, one
//! submodule a concern:
//!
//! - [`moments`]: mergeable central moments, the Jarque–Bera test, χ² and Student-t
//!   distribution functions, the χ² interval of a variance;
//! - [`estimators`]: least-squares line, Allan variance, autocorrelation, Pearson
//!   correlation and binomial tests;
//! - [`histogram`]: the log-binned histogram of the campaign's percentile bands.
//!
//! Everything is re-exported here, so callers name `crate::stats::Moments` and so on.

pub mod estimators;
pub mod histogram;
pub mod moments;

pub use estimators::*;
pub use histogram::*;
pub use moments::*;
