//! One Monte Carlo run: the truth and the INS side by side, sample by sample, and their
//! difference. Memory is fixed: nothing is stored per sample.

use crate::attitude::{from_euler_rad, to_euler_rad};
use crate::config::ModelConfig;
use crate::earth::{meridian_radius_m, transverse_radius_m};
use crate::imu_error::{ImuErrors, ImuLanes};
use crate::init_error::{initial_ins_state, offset_position};
use crate::math;
use crate::mechanization::{ImuSample, NavLanes, NavState, ins_step, ins_step_lanes};
use crate::rng::{LaneStreams, Streams, Tilt};
use crate::simd::{LaneArray, LaneCount, Lanes, SupportedLanes};
use crate::truth::Truth;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// INS − truth.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct NavErrors {
    /// Position error north, east, down (m).
    pub pos_ned_m: Vector3<f64>,
    /// Velocity error north, east, down (m/s).
    pub vel_ned_mps: Vector3<f64>,
    /// Roll, pitch, yaw of the error rotation q_ins ⊗ q_truth⁻¹ (rad).
    pub att_rpy_rad: Vector3<f64>,
}

impl NavErrors {
    /// Horizontal position error magnitude (m).
    pub fn horizontal_m(&self) -> f64 {
        math::hypot(self.pos_ned_m.x, self.pos_ned_m.y)
    }

    /// The position part of [`NavErrors::between`] alone, N, E, D (m): what a per-sample
    /// alert-limit check needs, without the attitude's Euler angles.
    pub fn position_between(ins: &NavState, truth: &NavState) -> Vector3<f64> {
        let s = math::sin(truth.lat_rad);
        let h = truth.height_m;
        Vector3::new(
            (ins.lat_rad - truth.lat_rad) * (meridian_radius_m(s) + h),
            (ins.lon_rad - truth.lon_rad) * (transverse_radius_m(s) + h) * math::cos(truth.lat_rad),
            -(ins.height_m - truth.height_m),
        )
    }

    /// The error of `ins` with respect to `truth`.
    pub fn between(ins: &NavState, truth: &NavState) -> Self {
        Self::with_position(Self::position_between(ins, truth), ins, truth)
    }

    /// [`NavErrors::between`] with its position part `pos_ned_m` already formed (from
    /// cached truth scales, say).
    pub(crate) fn with_position(pos_ned_m: Vector3<f64>, ins: &NavState, truth: &NavState) -> Self {
        Self {
            pos_ned_m,
            vel_ned_mps: ins.vel_ned_mps - truth.vel_ned_mps,
            att_rpy_rad: to_euler_rad(&(ins.q_nb * truth.q_nb.inverse())),
        }
    }
}

/// A run's complete dynamic state, for saving and restoring (FMU state, checkpoints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// The true trajectory's state.
    pub truth: Truth,
    /// The free-inertial navigation state.
    pub ins: NavState,
    /// The IMU error state.
    pub imu: ImuErrors,
    /// The random streams, at their current counters.
    pub streams: Streams,
    /// IMU samples integrated so far.
    pub samples_done: u64,
}

/// One run.
#[derive(Debug, Clone)]
pub struct Run {
    cfg: Arc<ModelConfig>,
    truth: Truth,
    ins: NavState,
    imu: ImuErrors,
    streams: Streams,
    samples_done: u64,
}

impl Run {
    /// Run `run_index` of the campaign keyed by `cfg.seed`: draws the random constants and
    /// the initial errors.
    pub fn new(cfg: Arc<ModelConfig>, run_index: u64) -> Self {
        let streams = Streams::new(cfg.seed, run_index);
        Self::with_streams(cfg, streams)
    }

    /// A run drawing from `streams` (for instance with a [`crate::rng::Tilt`] installed).
    pub fn with_streams(cfg: Arc<ModelConfig>, mut streams: Streams) -> Self {
        let truth = Truth::new(&cfg);
        let imu = ImuErrors::new(&cfg, &mut streams);
        let ins = initial_ins_state(truth.state(), &cfg, &mut streams);
        Self {
            cfg,
            truth,
            ins,
            imu,
            streams,
            samples_done: 0,
        }
    }

    /// As [`Run::new`], but the INS starts from truth plus exactly the given errors instead
    /// of drawing Table 1 errors: position offset N/E/D (m), velocity offset N/E/D (m/s) and
    /// roll/pitch/yaw offsets of the Euler angles (rad). Sensor errors are drawn as usual.
    /// Deterministic initial errors are what the closed-form exactness checks need.
    pub fn with_initial_errors(
        cfg: Arc<ModelConfig>,
        run_index: u64,
        d_pos_ned_m: Vector3<f64>,
        d_vel_ned_mps: Vector3<f64>,
        d_att_rpy_rad: Vector3<f64>,
    ) -> Self {
        let mut run = Self::new(cfg, run_index);
        let truth = *run.truth.state();
        let mut ins = truth;
        offset_position(&mut ins, &d_pos_ned_m);
        ins.vel_ned_mps += d_vel_ned_mps;
        let e = to_euler_rad(&truth.q_nb) + d_att_rpy_rad;
        ins.q_nb = from_euler_rad(e.x, e.y, e.z);
        run.ins = ins;
        run
    }

    /// The configuration the run was built from.
    pub fn config(&self) -> &ModelConfig {
        &self.cfg
    }

    /// Advances truth and INS by one IMU sample.
    #[inline]
    pub fn step(&mut self) {
        let dt = self.cfg.dt_s;
        let perfect = self.truth.advance(dt);
        let seen = self.imu.corrupt(&perfect, &self.cfg, &mut self.streams);
        ins_step(&mut self.ins, &seen, &self.cfg);
        self.samples_done += 1;
    }

    /// Advances by `n` samples.
    pub fn step_n(&mut self, n: u64) {
        for _ in 0..n {
            self.step();
        }
    }

    /// IMU samples done so far.
    pub fn samples_done(&self) -> u64 {
        self.samples_done
    }

    /// Time since the start (s), exact multiple of the IMU period.
    pub fn time_s(&self) -> f64 {
        self.samples_done as f64 * self.cfg.dt_s
    }

    /// Navigation errors (INS − truth) now.
    pub fn errors(&self) -> NavErrors {
        NavErrors::between(&self.ins, self.truth.state())
    }

    /// The INS navigation state now.
    pub fn ins(&self) -> &NavState {
        &self.ins
    }

    /// The truth now.
    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    /// The IMU error state now.
    pub fn imu_errors(&self) -> &ImuErrors {
        &self.imu
    }

    /// GNSS re-initialisation: the INS restarts from truth plus fresh Table 1 errors; the
    /// sensor errors carry on (GNSS does not calibrate them in the study's scheme).
    pub fn reinitialise(&mut self) {
        self.ins = initial_ins_state(self.truth.state(), &self.cfg, &mut self.streams);
    }

    /// Sets the held true sample of an external truth; `false` for a built-in trajectory.
    pub fn set_external_sample(&mut self, s: ImuSample) -> bool {
        self.truth.set_external_sample(s)
    }

    /// The complete dynamic state, to restore with bit-identical continuation.
    pub fn save(&self) -> RunState {
        RunState {
            truth: self.truth,
            ins: self.ins,
            imu: self.imu,
            streams: self.streams.clone(),
            samples_done: self.samples_done,
        }
    }

    /// Restores a saved state; `None` if its stream state is malformed.
    pub fn restore(cfg: Arc<ModelConfig>, s: &RunState) -> Option<Self> {
        if !s.streams.is_well_formed() {
            return None;
        }
        Some(Self {
            cfg,
            truth: s.truth,
            ins: s.ins,
            imu: s.imu,
            streams: s.streams.clone(),
            samples_done: s.samples_done,
        })
    }
}

/// `N` runs of the same configuration stepped together: the truth (deterministic, so
/// shared) is advanced once, each run's IMU errors and noise are drawn from its own streams
/// in the lanes of one vector ([`ImuLanes`], [`LaneStreams`]), and the `N` INS
/// mechanizations run in the lanes of one SIMD step. Lane i produces exactly the bits of
/// `Run::new(cfg, run_indices[i])`: the code is the same generic code and every lane
/// operation is IEEE-exact (see [`crate::simd`]), only faster. Build and step it inside
/// [`crate::simd::dispatch`] to get the wide instructions.
#[derive(Clone)]
pub struct RunBatch<const N: usize>
where
    LaneCount<N>: SupportedLanes<N>,
{
    cfg: Arc<ModelConfig>,
    truth: Truth,
    imu: ImuLanes<N>,
    streams: LaneStreams<N>,
    ins: NavLanes<Lanes<N>>,
    samples_done: u64,
}

impl<const N: usize> RunBatch<N>
where
    LaneCount<N>: SupportedLanes<N>,
{
    /// The runs `run_indices` of the campaign keyed by `cfg.seed`.
    pub fn new(cfg: Arc<ModelConfig>, run_indices: [u64; N]) -> Self {
        let runs = run_indices.map(|i| Run::new(cfg.clone(), i));
        Self::from_runs(cfg, runs)
    }

    /// `N` freshly constructed runs of `cfg` stepped together, each keeping its streams'
    /// tilt (see [`Run::with_streams`]).
    pub fn from_runs(cfg: Arc<ModelConfig>, runs: [Run; N]) -> Self {
        let lane = |f: &dyn Fn(&NavState) -> f64| {
            Lanes::<N>::from_array(std::array::from_fn(|i| f(&runs[i].ins)))
        };
        let vec3 = |f: &dyn Fn(&NavState) -> Vector3<f64>| {
            Vector3::new(lane(&|s| f(s).x), lane(&|s| f(s).y), lane(&|s| f(s).z))
        };
        let q = nalgebra::Quaternion::new(
            lane(&|s| s.q_nb.w),
            lane(&|s| s.q_nb.i),
            lane(&|s| s.q_nb.j),
            lane(&|s| s.q_nb.k),
        );
        let ins = NavLanes {
            lat_rad: lane(&|s| s.lat_rad),
            lon_rad: lane(&|s| s.lon_rad),
            height_m: lane(&|s| s.height_m),
            vel_ned_mps: vec3(&|s| s.vel_ned_mps),
            q_nb: nalgebra::UnitQuaternion::new_unchecked(q),
            sin_lat: lane(&|s| s.lat_trig().sin),
            cos_lat: lane(&|s| s.lat_trig().cos),
            inv_rn_h: lane(&|s| s.lat_trig().inv_rn_h),
        };
        Self {
            truth: runs[0].truth,
            imu: ImuLanes::new(&runs.each_ref().map(|r| r.imu)),
            streams: LaneStreams::from_runs(&runs.each_ref().map(|r| r.streams.clone())),
            ins,
            samples_done: 0,
            cfg,
        }
    }

    /// Advances all `N` runs by one IMU sample.
    #[inline(always)]
    pub fn step(&mut self) {
        let dt = self.cfg.dt_s;
        let perfect = self.truth.advance(dt);
        let (f, w) = self.imu.corrupt(&perfect, &self.cfg, &mut self.streams);
        ins_step_lanes(&mut self.ins, &f, &w, &self.cfg);
        self.samples_done += 1;
    }

    /// Advances by `n` samples.
    #[inline(always)]
    pub fn step_n(&mut self, n: u64) {
        for _ in 0..n {
            self.step();
        }
    }

    /// IMU samples integrated so far.
    pub fn samples_done(&self) -> u64 {
        self.samples_done
    }

    /// Time (s) since the start, `samples_done · dt_s`.
    pub fn time_s(&self) -> f64 {
        self.samples_done as f64 * self.cfg.dt_s
    }

    /// The INS state of lane `i`.
    pub fn ins(&self, i: usize) -> NavState {
        use simba::simd::SimdValue;
        let x = |v: Lanes<N>| v.extract(i);
        let s = &self.ins;
        NavState::new(
            x(s.lat_rad),
            x(s.lon_rad),
            x(s.height_m),
            s.vel_ned_mps.map(x),
            nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
                x(s.q_nb.w),
                x(s.q_nb.i),
                x(s.q_nb.j),
                x(s.q_nb.k),
            )),
        )
    }

    /// Latitude (rad), longitude (rad) and height (m) of every lane: all a position error
    /// needs, without building full states.
    #[inline(always)]
    pub fn positions(&self) -> [[f64; N]; 3] {
        let s = &self.ins;
        [
            s.lat_rad.to_array(),
            s.lon_rad.to_array(),
            s.height_m.to_array(),
        ]
    }

    /// The truth, shared by every lane.
    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    /// Removes and returns lane `i`'s [`Tilt`] (to read its likelihood ratio after the run).
    pub fn take_tilt(&mut self, i: usize) -> Option<Box<dyn Tilt>> {
        self.streams.take_tilt(i)
    }

    /// INS − truth of lane `i`.
    pub fn errors(&self, i: usize) -> NavErrors {
        NavErrors::between(&self.ins(i), self.truth.state())
    }
}

/// The errors of runs `runs` of `cfg` after `samples[k]` IMU samples (increasing), for every
/// k: `out[run - runs.start][k]`. Stepped on the current thread in [`RunBatch`]es of the
/// process's SIMD path ([`crate::simd::process_path`]), so each run's numbers are its bits
/// alone; compiled here, at the library's optimisation, whoever calls it.
pub fn errors_at_samples(
    cfg: &Arc<ModelConfig>,
    runs: std::ops::Range<u64>,
    samples: &[u64],
) -> Result<Vec<Vec<NavErrors>>, model_description::ValueError> {
    if let Some(w) = samples.windows(2).find(|w| w[0] > w[1]) {
        return Err(model_description::ValueError::new(
            "samples",
            format!("{} then {}", w[0], w[1]),
            "must not decrease",
        ));
    }
    let path = crate::simd::process_path()?;
    Ok(crate::simd::dispatch(path, ErrorsAt { cfg, runs, samples }))
}

/// The work of [`errors_at_samples`] for one SIMD path.
struct ErrorsAt<'a> {
    cfg: &'a Arc<ModelConfig>,
    runs: std::ops::Range<u64>,
    samples: &'a [u64],
}

impl crate::simd::Kernel for ErrorsAt<'_> {
    type Output = Vec<Vec<NavErrors>>;
    #[inline(always)]
    fn run<const N: usize>(self) -> Self::Output
    where
        LaneCount<N>: SupportedLanes<N>,
    {
        let mut out = Vec::with_capacity(self.runs.end.saturating_sub(self.runs.start) as usize);
        let mut g = self.runs.start;
        while g < self.runs.end {
            let live = ((self.runs.end - g) as usize).min(N);
            // Lanes past the last run repeat it; their results are dropped.
            let idx = std::array::from_fn(|i| g + i.min(live - 1) as u64);
            let mut batch = RunBatch::<N>::new(self.cfg.clone(), idx);
            let mut lanes = vec![Vec::with_capacity(self.samples.len()); live];
            for &k in self.samples {
                batch.step_n(k - batch.samples_done());
                for (i, l) in lanes.iter_mut().enumerate() {
                    l.push(batch.errors(i));
                }
            }
            out.extend(lanes);
            g += live as u64;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use model_description::Parameters;

    /// `errors_at_samples` refuses sample counts that decrease, naming them, and otherwise
    /// gives run i's errors alone (a range that ends inside a batch).
    #[test]
    fn errors_at_samples_checks_its_counts_and_gives_the_lone_runs() {
        let cfg = Arc::new(ModelConfig::new(&Parameters::default()).unwrap());
        let e = errors_at_samples(&cfg, 0..3, &[5, 4])
            .unwrap_err()
            .to_string();
        assert!(e.contains("samples") && e.contains("5 then 4"), "{e}");
        let got = errors_at_samples(&cfg, 3..22, &[0, 7, 7, 30]).unwrap();
        assert_eq!(got.len(), 19);
        for (j, r) in (3..22).enumerate() {
            let mut run = Run::new(cfg.clone(), r);
            for (k, n) in [0, 7, 7, 30].into_iter().enumerate() {
                run.step_n(n - run.samples_done());
                assert!(got[j][k] == run.errors(), "run {r}, count {n}");
            }
        }
    }

    /// Lane i of a batch of 4, 8 or 16 is run i alone, in either half of a 16-lane batch.
    #[test]
    fn batch_lanes_equal_single_runs_bit_for_bit() {
        for traj in [0, 1] {
            let p = Parameters {
                truth_trajectory: traj,
                gyro_turnon_sigma_dps: 0.01,
                accel_scale_sigma_ppm: 300.0,
                gyro_misalign_sigma_mrad: 1.0,
                ..Default::default()
            };
            let cfg = Arc::new(ModelConfig::new(&p).unwrap());
            let idx = [3, 9, 4, 100, 7, 0, 55, 12];
            let mut batch = RunBatch::<8>::new(cfg.clone(), idx);
            batch.step_n(500);
            let mut batch4 = RunBatch::<4>::new(cfg.clone(), [3, 9, 4, 100]);
            batch4.step_n(500);
            let idx16 = [3, 9, 4, 100, 7, 0, 55, 12, 31, 2, 64, 8, 19, 77, 5, 1];
            let mut batch16 = RunBatch::<16>::new(cfg.clone(), idx16);
            batch16.step_n(500);
            for (lane, &i) in idx.iter().enumerate() {
                if lane < 4 {
                    assert_eq!(batch4.errors(lane), batch.errors(lane));
                }
                assert_eq!(batch16.errors(lane), batch.errors(lane));
                let mut run = Run::new(cfg.clone(), i);
                run.step_n(500);
                assert_eq!(
                    batch.errors(lane),
                    run.errors(),
                    "trajectory {traj} lane {lane}"
                );
            }
            for (lane, &i) in idx16.iter().enumerate().skip(8) {
                let mut run = Run::new(cfg.clone(), i);
                run.step_n(500);
                assert_eq!(batch16.errors(lane), run.errors(), "16 lanes, lane {lane}");
            }
        }
    }
}
