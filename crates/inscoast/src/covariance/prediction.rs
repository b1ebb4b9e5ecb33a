//! What the companion predicts: the navigation error moments at one time ([`NavMoments`]:
//! σ, means, the horizontal and vertical marginals, exceedance probabilities) and
//! [`predict`], which runs one companion per source along a built-in trajectory.

use super::exceedance::prob_outside_circle;
use super::model::{E, R, TruthPoint, V};
use super::{Companion, HORIZON_S};
use crate::config::{ModelConfig, Trajectory};
use crate::math::norm_cdf;
use crate::mechanization::NavState;
use crate::source::{Source, SourceSet};
use model_description::ValueError;
use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Mean and covariance of the nine navigation errors [δr (m), δv (m/s), ε (rad)] at one time.
/// Independent sources add: the moments of a sum of sources are the sums of the moments.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavMoments {
    /// Time (s) since the start of the coast.
    pub time_s: f64,
    /// Mean of [δr (m), δv (m/s), ε (rad)] (deterministic biases).
    pub mean: SVector<f64, 9>,
    /// Covariance of the same nine errors, in their squared units.
    pub cov: SMatrix<f64, 9, 9>,
}

impl NavMoments {
    /// No error at `time_s`.
    pub fn zero(time_s: f64) -> Self {
        Self {
            time_s,
            mean: SVector::zeros(),
            cov: SMatrix::zeros(),
        }
    }

    fn sigma(&self, at: usize) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.cov[(at + i, at + i)].max(0.0).sqrt())
    }

    /// Mean position error N, E, D (m).
    pub fn position_mean_m(&self) -> Vector3<f64> {
        self.mean.fixed_rows::<3>(R).into_owned()
    }

    /// Mean velocity error N, E, D (m/s).
    pub fn velocity_mean_mps(&self) -> Vector3<f64> {
        self.mean.fixed_rows::<3>(V).into_owned()
    }

    /// Mean attitude error ε (rad).
    pub fn attitude_mean_rad(&self) -> Vector3<f64> {
        self.mean.fixed_rows::<3>(E).into_owned()
    }

    /// Position error 1σ N, E, D (m).
    pub fn position_sigma_m(&self) -> Vector3<f64> {
        self.sigma(R)
    }

    /// Velocity error 1σ N, E, D (m/s).
    pub fn velocity_sigma_mps(&self) -> Vector3<f64> {
        self.sigma(V)
    }

    /// Attitude error 1σ about N, E, D (rad).
    pub fn attitude_sigma_rad(&self) -> Vector3<f64> {
        self.sigma(E)
    }

    /// Mean (m) and covariance (m²) of the horizontal error.
    pub fn horizontal(&self) -> (Vector2<f64>, Matrix2<f64>) {
        let c = self.cov.fixed_view::<2, 2>(R, R);
        let off = 0.5 * (c[(0, 1)] + c[(1, 0)]);
        (
            Vector2::new(self.mean[R], self.mean[R + 1]),
            Matrix2::new(c[(0, 0)], off, off, c[(1, 1)]),
        )
    }

    /// Mean (m) and variance (m²) of the down error.
    pub fn vertical(&self) -> (f64, f64) {
        (self.mean[R + 2], self.cov[(R + 2, R + 2)])
    }

    /// sqrt(σ_N² + σ_E² + μ_N² + μ_E²) (m).
    pub fn horizontal_rms_m(&self) -> f64 {
        let (m, c) = self.horizontal();
        (c[(0, 0)] + c[(1, 1)] + m.norm_squared()).max(0.0).sqrt()
    }

    /// P(horizontal error > `limit_m`) for the 2-D Gaussian (unequal σ, mean).
    pub fn prob_horizontal_exceeds(&self, limit_m: f64) -> f64 {
        let (m, c) = self.horizontal();
        prob_outside_circle(m, c, limit_m)
    }

    /// P(|down error| > `limit_m`).
    pub fn prob_vertical_exceeds(&self, limit_m: f64) -> f64 {
        let (m, var) = self.vertical();
        if limit_m.is_nan() || var.is_nan() || var < 0.0 {
            return f64::NAN;
        }
        if limit_m < 0.0 {
            return 1.0;
        }
        if var == 0.0 {
            return if m.abs() > limit_m { 1.0 } else { 0.0 };
        }
        let s = var.sqrt();
        norm_cdf((-limit_m - m) / s) + norm_cdf((m - limit_m) / s)
    }
}

impl std::ops::Add for NavMoments {
    type Output = NavMoments;

    fn add(self, o: NavMoments) -> NavMoments {
        NavMoments {
            time_s: self.time_s,
            mean: self.mean + o.mean,
            cov: self.cov + o.cov,
        }
    }
}

/// The companion's prediction at requested times, per active source and in total.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Requested times (s), ascending.
    pub times_s: Vec<f64>,
    /// The active sources, in [`Source::ALL`] order.
    pub sources: Vec<Source>,
    /// `per_source[i][k]`: source `sources[i]` alone at `times_s[k]`.
    pub per_source: Vec<Vec<NavMoments>>,
    /// All sources together (sum of `per_source`: the sources are independent).
    pub total: Vec<NavMoments>,
}

impl Prediction {
    /// The moments of `source` alone, if it is active.
    pub fn source(&self, source: Source) -> Option<&[NavMoments]> {
        let i = self.sources.iter().position(|&s| s == source)?;
        Some(&self.per_source[i])
    }

    /// The moments of all active sources together.
    pub fn total(&self) -> &[NavMoments] {
        &self.total
    }
}

/// Predicts the error moments at `times_s` (s, non-decreasing, ≥ 0) of a built-in truth
/// trajectory, for each source of `sources` that is active in `cfg`, and their total.
///
/// Stationary truth: exact for any times, using binary powers of the IMU period's (Φ, Q_d),
/// so an hour costs a few dozen matrix products. Coordinated turn: stepped at the IMU period
/// along the analytic turn, F at each step's mid-point (cost grows with the duration).
/// An external truth has no trajectory to predict along: use a [`Companion`] sample by sample.
pub fn predict(
    cfg: &ModelConfig,
    times_s: &[f64],
    sources: SourceSet,
) -> Result<Prediction, ValueError> {
    let mut prev = 0.0;
    for (i, &t) in times_s.iter().enumerate() {
        if !t.is_finite() || t < prev {
            return Err(ValueError::new(
                format!("times_s[{i}]"),
                t,
                "must be finite, ≥ 0 and not before the previous time",
            ));
        }
        if t > HORIZON_S {
            return Err(ValueError::new(
                format!("times_s[{i}]"),
                t,
                format!("must be <= {HORIZON_S} s, the covariance companion's horizon"),
            ));
        }
        prev = t;
    }
    let active: Vec<Source> = sources.iter().filter(|&s| cfg.active(s)).collect();
    let mut companions: Vec<Companion> = active
        .iter()
        .map(|&s| Companion::new(cfg, SourceSet::of(&[s])))
        .collect();
    let mut per_source = vec![Vec::with_capacity(times_s.len()); active.len()];
    match cfg.trajectory {
        Trajectory::Stationary => {
            for (c, out) in companions.iter_mut().zip(per_source.iter_mut()) {
                let mut t_prev = 0.0;
                for &t in times_s {
                    c.advance_invariant(t - t_prev);
                    t_prev = t;
                    out.push(NavMoments {
                        time_s: t,
                        ..c.nav_moments()
                    });
                }
            }
        }
        Trajectory::CoordinatedTurn {
            speed_mps,
            rate_rps,
            heading0_rad,
        } => {
            let mut turn =
                crate::truth::CoordinatedTurn::new(cfg, speed_mps, rate_rps, heading0_rad);
            for &t in times_s {
                propagate_turn(&mut turn, &mut companions, t, cfg.dt_s);
                for (c, out) in companions.iter().zip(per_source.iter_mut()) {
                    out.push(NavMoments {
                        time_s: t,
                        ..c.nav_moments()
                    });
                }
            }
        }
        Trajectory::External => {
            return Err(ValueError::new(
                "truth_from_inputs",
                true,
                "predict needs a built-in trajectory (stationary or coordinated turn); \
                 with an external truth, propagate a Companion sample by sample",
            ));
        }
    }
    let total = times_s
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            per_source
                .iter()
                .fold(NavMoments::zero(t), |acc, s| acc + s[k])
        })
        .collect();
    Ok(Prediction {
        times_s: times_s.to_vec(),
        sources: active,
        per_source,
        total,
    })
}

/// Propagates `companions` along the analytic `turn` from its current time to `t_end_s`, in
/// steps of `dt_s` on the generator's own clock (sums of dt, as the run advances it); a time
/// off the IMU grid ends with one shorter step. F is taken at each step's exact mid-point.
pub(super) fn propagate_turn(
    turn: &mut crate::truth::CoordinatedTurn,
    companions: &mut [Companion],
    t_end_s: f64,
    dt_s: f64,
) {
    while t_end_s - turn.time_s > 1e-9 * dt_s {
        let h = (t_end_s - turn.time_s).min(dt_s);
        let lat0 = turn.lat_rad;
        let t_mid = turn.time_s + 0.5 * h;
        let sample = turn.next_sample(h);
        let q_mid = turn.attitude(t_mid);
        let mid = TruthPoint {
            state: NavState::new(
                0.5 * (lat0 + turn.lat_rad),
                turn.lon_rad,
                turn.height_m,
                turn.velocity_ned_mps(t_mid),
                q_mid,
            ),
            f_n_mps2: q_mid.transform_vector(&sample.f_b_mps2),
        };
        let end_state = turn.state();
        let end = TruthPoint {
            state: end_state,
            f_n_mps2: end_state.q_nb.transform_vector(&sample.f_b_mps2),
        };
        for c in companions.iter_mut() {
            c.step_held_unshared(h, &mid, &end);
        }
    }
}
