//! The detectors. Each takes the parameters (and, where it matters, a seeded defect), runs
//! the model and returns a [`Verdict`]; the pass tests and the mutation tests call the same
//! functions, so a detector shown to trip is the detector that passes the model.
//!
//! - [`deterministic`]: exact single-source laws, the Schuler hour, perfect sensors;
//! - [`statistical`]: Monte Carlo against PAPER.md's closed-form variances and growth laws;
//! - [`noise_model`]: Allan deviation and autocorrelation of the sensor errors;
//! - [`mechanization`]: the error a dropped Earth-model term leaves.
//!
//! Everything is re-exported here, so callers name `checks::short_term_exactness` and so on.

pub mod deterministic;
pub mod mechanization;
pub mod noise_model;
pub mod statistical;

pub use deterministic::*;
pub use mechanization::*;
pub use noise_model::*;
pub use statistical::*;
