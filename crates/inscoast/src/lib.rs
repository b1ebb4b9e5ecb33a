//! inscoast: free-inertial error propagation of a low-cost MEMS strapdown INS coasting after
//! GNSS loss, after Felux, Rippl & Grosch (DLR).
//!
//! A truth ([`Truth`]) and an INS mechanization ([`mechanization`], [`earth`]) run side by
//! side in the NED frame; the INS is fed samples corrupted by the named error sources
//! ([`Source`], [`ImuErrors`]; datasheet terms and IMU presets in [`imu_spec`]) from
//! deterministic per-source streams ([`rng`]); a [`Run`] gives INS − truth. [`covariance`]
//! predicts the same errors analytically; [`stats`] and [`campaign`] turn many runs into the
//! study's numbers; [`integrity`] estimates small exceedance probabilities; [`sim`] is the
//! stepped model the FMU wraps. Parameters come from the one variable table,
//! [`model_description`], and are checked into a [`ModelConfig`]. [`simd`] picks the
//! instruction set batched runs use at run time; it holds the crate's only `unsafe`.
//!
//! The root re-exports what a user of the model needs; the modules that stay public are the
//! ones with more to navigate (the engine, the companion, the Earth model, the statistics).
//!
//! # Example
//!
//! One run of the study's configuration, then a campaign of the gyros alone (the study's
//! mean horizontal error at 20 s: 13.1 m):
//!
//! ```
//! use inscoast::{
//!     CampaignSpec, Component, ModelConfig, Parameters, Run, Scenario, run_campaign,
//!     scenario_config,
//! };
//! use std::sync::Arc;
//!
//! let p = Parameters::default();
//!
//! // One run: run index 0 of the table's seed, 20 s of coasting at the IMU rate.
//! let cfg = Arc::new(ModelConfig::new(&p)?);
//! let mut run = Run::new(cfg.clone(), 0);
//! run.step_n((20.0 / cfg.dt_s).round() as u64);
//! let e = run.errors();
//! println!("run 0 at {} s: horizontal error {:.2} m", run.time_s(), e.horizontal_m());
//! assert!(e.horizontal_m().is_finite());
//!
//! // A campaign: 100 runs of the gyro sources alone, statistics streamed per output time.
//! let gyros = Scenario::by_name("gyros").expect("a study scenario");
//! let stats = run_campaign(&scenario_config(&p, &gyros)?, &CampaignSpec::new(100, 20.0), &|_| {})?;
//! let mean_m = stats.final_stats().get(Component::Horizontal).mean;
//! println!("gyros alone, mean horizontal error at 20 s: {mean_m:.2} m");
//! assert!((mean_m - 13.1).abs() < 0.3 * 13.1, "{mean_m}");
//! # Ok::<(), inscoast::ValueError>(())
//! ```

#![deny(unsafe_code)]
#![deny(missing_docs)]

mod attitude;
pub mod campaign;
mod config;
pub mod covariance;
pub mod earth;
mod imu_error;
pub mod imu_spec;
mod init_error;
pub mod integrity;
pub mod math;
pub mod mechanization;
#[cfg(feature = "mutations")]
pub mod mutation;
pub mod rng;
mod run;
pub mod sim;
#[allow(unsafe_code)]
pub mod simd;
mod source;
pub mod stats;
mod truth;

pub use campaign::{
    Axis, CampaignSpec, CampaignStats, Component, Crossing, Scenario, TimeStats, run_campaign,
    scenario_config,
};
pub use config::{ConfigError, ModelConfig, SensorNoise, Trajectory};
pub use covariance::{NavMoments, Prediction, predict};
pub use imu_error::{ImuErrors, ImuLanes, TriadErrors};
pub use imu_spec::{PRESETS, Preset, preset};
pub use model_description::{Parameters, Value, ValueError};
pub use run::{NavErrors, Run, RunBatch, RunState, errors_at_samples};
pub use sim::Simulation;
pub use simd::SimdPath;
pub use source::{N_SOURCES, Source, SourceSet};
pub use stats::{JarqueBera, Moments};
pub use truth::{CoordinatedTurn, Truth};
