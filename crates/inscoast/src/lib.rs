//! inscoast: free-inertial error propagation of a low-cost MEMS strapdown INS coasting after
//! GNSS loss, after Felux, Rippl & Grosch (DLR).
//!
//! A truth and an INS mechanization run side by side in the NED frame ([`mechanization`],
//! [`earth`]); the INS is fed samples corrupted by the named error sources ([`imu_error`],
//! [`init_error`], [`source`]; datasheet terms and IMU presets in [`imu_spec`]) from
//! deterministic per-source streams ([`rng`]); [`run`] gives INS − truth. [`covariance`] predicts the same errors analytically; [`stats`] and
//! [`campaign`] turn many runs into the study's numbers; [`sim`] is the stepped model the FMU
//! wraps. Parameters come from the one variable table, [`model_description`]. [`simd`] picks
//! the instruction set batched runs use at run time; it holds the crate's only `unsafe`.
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

pub mod attitude;
#[allow(missing_docs)]
pub mod campaign;
pub mod config;
#[allow(missing_docs)]
pub mod covariance;
pub mod earth;
#[allow(missing_docs)]
pub mod imu_error;
pub mod imu_spec;
pub mod init_error;
#[allow(missing_docs)]
pub mod integrity;
#[allow(missing_docs)]
pub mod mechanization;
#[cfg(feature = "mutations")]
pub mod mutation;
#[allow(missing_docs)]
pub mod rng;
#[allow(missing_docs)]
pub mod run;
#[allow(missing_docs)]
pub mod sim;
#[allow(unsafe_code, missing_docs)]
pub mod simd;
pub mod source;
pub mod stats;
pub mod truth;

pub use campaign::{
    Axis, CampaignSpec, CampaignStats, Component, Crossing, Scenario, TimeStats, run_campaign,
    scenario_config,
};
pub use config::{ModelConfig, SensorNoise, Trajectory};
pub use covariance::{NavMoments, Prediction, predict};
pub use imu_spec::{PRESETS, Preset, preset};
pub use model_description::{Parameters, Value, ValueError};
pub use run::{NavErrors, Run};
pub use sim::Simulation;
pub use simd::SimdPath;
pub use source::{Source, SourceSet};
pub use stats::{JarqueBera, Moments};
