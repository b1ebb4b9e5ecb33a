//! The saved state of a [`Simulation`]: what it consists of, and saving and restoring it
//! bit for bit (the FMU's get/set FMU state and serialisation wrap it).

use super::Simulation;
use crate::covariance::{Companion, TruthPoint};
use crate::run::{Run, RunState};
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// The dynamic state of a [`Simulation`], complete: restoring it continues bit-identically.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimState {
    /// The run's state.
    pub run: RunState,
    /// The covariance companion's state.
    pub companion: Companion,
    /// IMU sample at which the current coast (GNSS lost) began.
    pub coast_start_samples: u64,
    /// Whether the horizontal error has exceeded the HAL during this coast (latched).
    pub hal_exceeded: bool,
    /// Whether the vertical error has exceeded the VAL during this coast (latched).
    pub val_exceeded: bool,
    /// The last `gnss_available` input.
    pub gnss_available: bool,
    /// The last truth input: specific force (m/s²) x, y, z, then angular rate (deg/s) x, y, z.
    pub truth_sample: [f64; 6],
    /// Horizontal alert limit (m).
    pub hal_m: f64,
    /// Vertical alert limit (m).
    pub val_m: f64,
    /// Integrity risk of the protection-level outputs.
    pub integrity_risk: f64,
    /// IMU sample the companion is at (the last grid point).
    pub grid_start_samples: u64,
    /// Truth points recorded around the middle of the current grid interval.
    pub grid_mid: [Option<TruthPoint>; 2],
}

impl Simulation {
    /// The complete dynamic state; [`Simulation::restore`] continues bit-identically.
    pub fn save(&self) -> SimState {
        SimState {
            run: self.run.save(),
            companion: self.companion.clone(),
            coast_start_samples: self.coast_start_samples,
            hal_exceeded: self.hal_exceeded,
            val_exceeded: self.val_exceeded,
            gnss_available: self.gnss_available,
            truth_sample: self.truth_sample,
            hal_m: self.hal_m,
            val_m: self.val_m,
            integrity_risk: self.integrity_risk,
            grid_start_samples: self.grid_start_samples,
            grid_mid: self.grid_mid,
        }
    }

    /// Restores a saved state into a simulation of the same parameters; `None` if the state
    /// does not fit them.
    pub fn restore(&mut self, s: &SimState) -> Option<()> {
        let r = s.integrity_risk;
        if s.coast_start_samples > s.run.samples_done || r.is_nan() || r <= 0.0 || r >= 1.0 {
            return None;
        }
        // The companion's grid starts at the coast's start and lags the run by less than
        // one interval.
        let g = s.grid_start_samples;
        let k = self.grid_samples;
        if g < s.coast_start_samples
            || g > s.run.samples_done
            || s.run.samples_done - g >= k
            || !(g - s.coast_start_samples).is_multiple_of(k)
        {
            return None;
        }
        self.run = Run::restore(self.cfg.clone(), &s.run)?;
        self.companion = s.companion.clone();
        self.coast_start_samples = s.coast_start_samples;
        self.hal_exceeded = s.hal_exceeded;
        self.val_exceeded = s.val_exceeded;
        self.gnss_available = s.gnss_available;
        self.truth_sample = s.truth_sample;
        self.hal_m = s.hal_m;
        self.val_m = s.val_m;
        self.integrity_risk = s.integrity_risk;
        self.grid_start_samples = g;
        self.grid_mid = s.grid_mid;
        self.deferred = OnceLock::new();
        Some(())
    }
}
