//! Covariance companion: the linearised error-state model propagated exactly over each step.
//! (Placeholder API; the implementation lands with the covariance work.)

use crate::config::ModelConfig;
use crate::mechanization::NavState;
use crate::source::SourceSet;
use nalgebra::{Matrix2, Vector2, Vector3};

/// Error covariance (and mean, for deterministic sources) of one set of sources.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Companion {
    time_s: f64,
}

impl Companion {
    /// The companion of `cfg` restricted to `sources`, at t = 0 (initial covariance).
    pub fn new(cfg: &ModelConfig, sources: SourceSet) -> Self {
        let _ = (cfg, sources);
        Self { time_s: 0.0 }
    }

    /// Propagates over one step of `dt_s` along the true state `truth` with true specific
    /// force `f_n_mps2` (NED).
    pub fn propagate(&mut self, dt_s: f64, truth: &NavState, f_n_mps2: &Vector3<f64>) {
        let _ = (truth, f_n_mps2);
        self.time_s += dt_s;
    }

    /// GNSS re-initialisation: navigation block back to its initial covariance, cross terms
    /// with the sensor states cleared, sensor states kept.
    pub fn reset_navigation(&mut self) {}

    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Position error 1σ north, east, down (m).
    pub fn position_sigma_m(&self) -> Vector3<f64> {
        Vector3::zeros()
    }

    /// Horizontal RMS error sqrt(σ_N² + σ_E² + μ_N² + μ_E²) (m).
    pub fn horizontal_rms_m(&self) -> f64 {
        0.0
    }

    /// Mean and covariance of the horizontal (N, E) position error.
    pub fn horizontal(&self) -> (Vector2<f64>, Matrix2<f64>) {
        (Vector2::zeros(), Matrix2::zeros())
    }

    /// Probability that the horizontal error exceeds `limit_m` now.
    pub fn prob_horizontal_exceeds(&self, limit_m: f64) -> f64 {
        let _ = limit_m;
        0.0
    }
}
