//! The variable table itself: every row, and the typed [`Parameters`], [`Inputs`] and
//! [`Outputs`] the `table!` macro generates from the rows, with get/set by name and the row
//! look-ups. One concern, a long table: the rows are the model's interface.

use crate::{Bound, Causality, Kind, Value, ValueError, Variability, Variable};

/// The parameters of the study's ten magnitudes (Table 1, the GNSS initialisation errors;
/// Table 2, the IMU's Gauss–Markov drives and white noises): a zero turns that source off,
/// which is how a master without a source mask runs one source alone.
pub const STUDY_SIGMAS: [&str; 10] = [
    "init_pos_sigma_m",
    "init_vel_sigma_h_mps",
    "init_vel_sigma_v_mps",
    "init_roll_sigma_deg",
    "init_pitch_sigma_deg",
    "init_yaw_sigma_deg",
    "gyro_gm_drive_dps",
    "gyro_white_dps",
    "accel_gm_drive_g",
    "accel_white_g",
];

/// Looks a variable up by name.
pub fn by_name(name: &str) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.name == name)
}

/// Looks a variable up by value reference.
pub fn by_vr(kind: Kind, vr: u32) -> Option<&'static Variable> {
    VARIABLES
        .iter()
        .find(|v| v.kind == kind && v.value_reference == vr)
}

/// `set` (checked against the row) and `get` by name, for the struct of one causality's rows.
macro_rules! access_by_name {
    ($ty:ident, $article:literal, $what:literal, $( $n:ident : $k:ident ),*) => {
        impl $ty {
            #[doc = concat!("Sets ", $article, " ", $what, " by name after checking it against the table.")]
            pub fn set(&mut self, name: &str, value: Value) -> Result<(), ValueError> {
                match name {
                    $( stringify!($n) => {
                        by_name(name).expect("table row").check(value)?;
                        if let Value::$k(v) = value { self.$n = v; }
                        Ok(())
                    } )*
                    _ => Err(ValueError::new(name, value, concat!("no ", $what, " of that name"))),
                }
            }

            #[doc = concat!("Reads ", $article, " ", $what, " by name.")]
            pub fn get(&self, name: &str) -> Option<Value> {
                match name { $( stringify!($n) => Some(Value::$k(self.$n)), )* _ => None }
            }
        }
    };
}

macro_rules! table {
    (
        parameters { $( $pn:ident : $pk:ident = $ps:expr, vr $pvr:literal, $pvar:ident,
                        unit $pu:literal, min $pmin:expr, max $pmax:expr, inf $pinf:literal,
                        $pd:literal; )* }
        inputs { $( $in_:ident : $ik:ident = $is:expr, vr $ivr:literal, $ivar:ident,
                    unit $iu:literal, min $imin:expr, max $imax:expr, $id:literal; )* }
        outputs { $( $on:ident : $ok:ident, vr $ovr:literal, $ovar:ident,
                     unit $ou:literal, $od:literal; )* }
    ) => {
        /// Every variable, in the order of ModelVariables (1-based index = position + 1).
        pub static VARIABLES: &[Variable] = &[
            $( Variable { name: stringify!($pn), value_reference: $pvr, kind: Kind::$pk,
                causality: Causality::Parameter, variability: Variability::$pvar,
                start: Some(Value::$pk($ps)), unit: $pu, min: $pmin, max: $pmax,
                allows_infinity: $pinf, description: $pd }, )*
            $( Variable { name: stringify!($in_), value_reference: $ivr, kind: Kind::$ik,
                causality: Causality::Input, variability: Variability::$ivar,
                start: Some(Value::$ik($is)), unit: $iu, min: $imin, max: $imax,
                allows_infinity: false, description: $id }, )*
            $( Variable { name: stringify!($on), value_reference: $ovr, kind: Kind::$ok,
                causality: Causality::Output, variability: Variability::$ovar,
                start: None, unit: $ou, min: Bound::None, max: Bound::None,
                allows_infinity: false, description: $od }, )*
        ];

        /// The model's parameters, one field per parameter row of the table, in its units.
        #[derive(Debug, Clone, PartialEq)]
        pub struct Parameters { $( #[doc = $pd] pub $pn: kind_ty!($pk), )* }

        impl Default for Parameters {
            /// The table's start values: the study's defaults.
            fn default() -> Self { Self { $( $pn: $ps, )* } }
        }

        impl Parameters {
            /// Checks every field against the table (a struct built in code bypasses `set`).
            pub fn validate(&self) -> Result<(), ValueError> {
                $( by_name(stringify!($pn)).expect("table row").check(Value::$pk(self.$pn))?; )*
                Ok(())
            }
        }

        /// The model's inputs, held over each communication step.
        #[derive(Debug, Clone, PartialEq)]
        pub struct Inputs { $( #[doc = $id] pub $in_: kind_ty!($ik), )* }

        impl Default for Inputs {
            fn default() -> Self { Self { $( $in_: $is, )* } }
        }

        access_by_name!(Parameters, "a", "parameter", $( $pn: $pk ),*);
        access_by_name!(Inputs, "an", "input", $( $in_: $ik ),*);

        /// The model's outputs, in the table's units.
        #[derive(Debug, Clone, PartialEq, Default)]
        pub struct Outputs { $( #[doc = $od] pub $on: kind_ty!($ok), )* }

        /// Number of output rows.
        pub const OUTPUT_COUNT: usize = [$( stringify!($on) ),*].len();

        impl Outputs {
            /// Reads an output by name.
            pub fn get(&self, name: &str) -> Option<Value> {
                match name { $( stringify!($on) => Some(Value::$ok(self.$on)), )* _ => None }
            }

            /// Every output, in the order of the output rows of [`VARIABLES`]: lets the FMU
            /// answer a get by position instead of matching names on every step.
            pub fn values(&self) -> [Value; OUTPUT_COUNT] {
                [ $( Value::$ok(self.$on), )* ]
            }
        }
    };
}

impl Parameters {
    /// The Real parameter furthest along the way from its start value to the declared bound
    /// it moves toward, as "name = value": the likeliest cause when the model's numbers
    /// overflow. `None` when every Real parameter is at its start value.
    pub fn likely_culprit(&self) -> Option<String> {
        let mut best: Option<(f64, &Variable, f64)> = None;
        for v in VARIABLES
            .iter()
            .filter(|v| v.causality == Causality::Parameter && v.kind == Kind::Real)
        {
            let (Some(Value::Real(x)), Some(Value::Real(x0))) = (self.get(v.name), v.start) else {
                continue;
            };
            if x == x0 {
                continue;
            }
            let bound = if x > x0 { v.max } else { v.min };
            let share = match bound.value() {
                Some(b) if b != x0 && x.is_finite() => (x - x0) / (b - x0),
                _ => f64::INFINITY,
            };
            if best.is_none_or(|(s, _, _)| share > s) {
                best = Some((share, v, x));
            }
        }
        best.map(|(_, v, x)| format!("{} = {x}", v.name))
    }
}

macro_rules! kind_ty {
    (Real) => {
        f64
    };
    (Integer) => {
        i32
    };
    (Boolean) => {
        bool
    };
}

use Bound::{Inclusive as In, None as Free};

table! {
    parameters {
        seed: Integer = 1, vr 1, Fixed, unit "", min In(0.0), max Free, inf false,
            "Random seed; a run's numbers are keyed by (seed, run_index, source).";
        run_index: Integer = 0, vr 2, Fixed, unit "", min In(0.0), max Free, inf false,
            "Monte Carlo run index: run i of a CLI campaign with the same seed.";
        imu_rate_hz: Real = 100.0, vr 3, Fixed, unit "Hz", min In(1.0e-3), max In(1.0e5), inf false,
            "IMU sampling rate (Hz); the study leaves it unstated, 100 Hz assumed. Up to 100 kHz (faster is no MEMS IMU); down to 0.001 Hz so that the error processes can be sampled at the Allan τ of long bias correlation times (below about 1 Hz the mechanization itself is coarse).";
        latitude_deg: Real = 48.081_333_333_333_33, vr 4, Fixed, unit "deg", min In(-89.0), max In(89.0), inf false,
            "True initial geodetic latitude (deg); default DLR Oberpfaffenhofen 48°04.88' N. At most 89° from the equator: the NED frame's longitude rate (1/cos φ) is singular at the poles, and 111 km from one it still keeps every error this model produces small against the distance to it.";
        longitude_deg: Real = 11.283, vr 5, Fixed, unit "deg", min In(-180.0), max In(360.0), inf false,
            "True initial longitude (deg); default 11°16.98' E.";
        height_m: Real = 1000.0, vr 6, Fixed, unit "m", min In(-1000.0), max In(100_000.0), inf false,
            "True initial height above the WGS-84 ellipsoid (m).";
        init_pos_sigma_m: Real = 0.5, vr 10, Fixed, unit "m", min In(0.0), max In(1000.0), inf false,
            "Initial position error 1σ per axis N/E/D (m), Table 1. At most 1 km: a GNSS fix worse than that initialises nothing.";
        init_vel_sigma_h_mps: Real = 0.004, vr 11, Fixed, unit "m/s", min In(0.0), max In(10.0), inf false,
            "Initial horizontal velocity error 1σ per axis (m/s), Table 1. At most 10 m/s: GNSS Doppler velocity is good to cm/s, 10 m/s is a failed fix.";
        init_vel_sigma_v_mps: Real = 0.01, vr 12, Fixed, unit "m/s", min In(0.0), max In(10.0), inf false,
            "Initial vertical velocity error 1σ (m/s), Table 1. At most 10 m/s, as the horizontal one.";
        init_roll_sigma_deg: Real = 0.1, vr 13, Fixed, unit "deg", min In(0.0), max In(10.0), inf false,
            "Initial roll error 1σ (deg); Table 1 'horizontally' read as roll.";
        init_pitch_sigma_deg: Real = 0.15, vr 14, Fixed, unit "deg", min In(0.0), max In(10.0), inf false,
            "Initial pitch error 1σ (deg); Table 1 'vertically' read as pitch (see README).";
        init_yaw_sigma_deg: Real = 0.15, vr 15, Fixed, unit "deg", min In(0.0), max In(10.0), inf false,
            "Initial yaw error 1σ (deg); Table 1 'vertically' (see README).";
        gyro_gm_tau_s: Real = 5.5, vr 20, Fixed, unit "s", min In(0.001), max In(1.0e6), inf true,
            "Gyro Gauss–Markov correlation time τ (s), calibrated to the study's gyro mean (`inscoast calibrate`); +inf in the library means a random walk. 1 ms to 10⁶ s: a shorter τ is white noise at any IMU rate, a longer one a random walk over any coast (use +inf).";
        gyro_gm_drive_dps: Real = 0.05, vr 21, Fixed, unit "deg/s/rts", min In(0.0), max In(10.0), inf false,
            "Gyro Gauss–Markov driving noise, Table 2: density in °/s/√s (default convention) or steady-state σ in °/s. At most 10: 200 times the study's MEMS value.";
        gyro_white_dps: Real = 0.05, vr 22, Fixed, unit "deg/s", min In(0.0), max In(10.0), inf false,
            "Gyro white sampling noise, Table 2: σ per sample at the IMU rate (default) or density. At most 10 °/s: 200 times the study's MEMS value.";
        accel_gm_tau_s: Real = 0.397, vr 23, Fixed, unit "s", min In(0.001), max In(1.0e6), inf true,
            "Accelerometer Gauss–Markov correlation time τ (s), calibrated to the study's accelerometer mean (`inscoast calibrate`). 1 ms to 10⁶ s, as for the gyro.";
        accel_gm_drive_g: Real = 0.001, vr 24, Fixed, unit "g/rts", min In(0.0), max In(1.0), inf false,
            "Accelerometer Gauss–Markov driving noise, Table 2: density in g/√s (default) or steady-state σ in g. At most 1: 1000 times the study's value.";
        accel_white_g: Real = 0.001, vr 25, Fixed, unit "g", min In(0.0), max In(1.0), inf false,
            "Accelerometer white sampling noise, Table 2: σ per sample at the IMU rate (default) or density. At most 1 g: a noisier accelerometer cannot sense gravity.";
        gm_convention: Integer = 0, vr 26, Fixed, unit "", min In(0.0), max In(1.0), inf false,
            "Gauss–Markov parameterisation: 0 = driving-noise density (study, default), 1 = steady-state σ.";
        white_convention: Integer = 0, vr 27, Fixed, unit "", min In(0.0), max In(1.0), inf false,
            "White-noise parameterisation: 0 = σ per sample at the IMU rate (default), 1 = density per √s.";
        gm_start_steady: Boolean = false, vr 28, Fixed, unit "", min Free, max Free, inf false,
            "Gauss–Markov bias starts from its steady-state distribution (true) or from zero (false, default).";
        gyro_bias_x_dps: Real = 0.0, vr 30, Fixed, unit "deg/s", min In(-100.0), max In(100.0), inf false,
            "Deterministic constant gyro bias, body x (°/s). Within ±100 °/s: a bias of that size is a failed gyro.";
        gyro_bias_y_dps: Real = 0.0, vr 31, Fixed, unit "deg/s", min In(-100.0), max In(100.0), inf false,
            "Deterministic constant gyro bias, body y (°/s). Within ±100 °/s: a bias of that size is a failed gyro.";
        gyro_bias_z_dps: Real = 0.0, vr 32, Fixed, unit "deg/s", min In(-100.0), max In(100.0), inf false,
            "Deterministic constant gyro bias, body z (°/s). Within ±100 °/s: a bias of that size is a failed gyro.";
        accel_bias_x_g: Real = 0.0, vr 33, Fixed, unit "g", min In(-16.0), max In(16.0), inf false,
            "Deterministic constant accelerometer bias, body x (g). Within ±16 g, the widest MEMS accelerometer range.";
        accel_bias_y_g: Real = 0.0, vr 34, Fixed, unit "g", min In(-16.0), max In(16.0), inf false,
            "Deterministic constant accelerometer bias, body y (g). Within ±16 g, the widest MEMS accelerometer range.";
        accel_bias_z_g: Real = 0.0, vr 35, Fixed, unit "g", min In(-16.0), max In(16.0), inf false,
            "Deterministic constant accelerometer bias, body z (g). Within ±16 g, the widest MEMS accelerometer range.";
        gyro_turnon_sigma_dps: Real = 0.0, vr 40, Fixed, unit "deg/s", min In(0.0), max In(10.0), inf false,
            "Random turn-on gyro bias 1σ per axis (°/s), constant over a run. At most 10 °/s.";
        accel_turnon_sigma_g: Real = 0.0, vr 41, Fixed, unit "g", min In(0.0), max In(1.0), inf false,
            "Random turn-on accelerometer bias 1σ per axis (g), constant over a run. At most 1 g.";
        gyro_scale_sigma_ppm: Real = 0.0, vr 42, Fixed, unit "ppm", min In(0.0), max In(1.0e5), inf false,
            "Gyro scale-factor error 1σ per axis (ppm).";
        accel_scale_sigma_ppm: Real = 0.0, vr 43, Fixed, unit "ppm", min In(0.0), max In(1.0e5), inf false,
            "Accelerometer scale-factor error 1σ per axis (ppm).";
        gyro_misalign_sigma_mrad: Real = 0.0, vr 44, Fixed, unit "mrad", min In(0.0), max In(100.0), inf false,
            "Gyro axis misalignment 1σ per off-diagonal element (mrad).";
        accel_misalign_sigma_mrad: Real = 0.0, vr 45, Fixed, unit "mrad", min In(0.0), max In(100.0), inf false,
            "Accelerometer axis misalignment 1σ per off-diagonal element (mrad).";
        gyro_rrw_dps_per_rts: Real = 0.0, vr 46, Fixed, unit "deg/s/rts", min In(0.0), max In(1.0), inf false,
            "Gyro rate random walk density K (°/s/√s): the bias is a Wiener process. At most 1: a drift of 60 °/s in an hour.";
        accel_rrw_g_per_rts: Real = 0.0, vr 47, Fixed, unit "g/rts", min In(0.0), max In(0.1), inf false,
            "Accelerometer bias random walk density (g/√s). At most 0.1: a drift of 6 g in an hour.";
        hal_m: Real = 15.3, vr 50, Tunable, unit "m", min In(0.01), max In(1.0e5), inf false,
            "Horizontal alert limit (m): 15.3 CAT III (study), 17.3 CAT II, 40 CAT I. 1 cm to 100 km: no navigation alert limit lies outside.";
        val_m: Real = 5.3, vr 51, Tunable, unit "m", min In(0.01), max In(1.0e5), inf false,
            "Vertical alert limit (m): 5.3 CAT II/III, 10 CAT I. 1 cm to 100 km, as hal_m.";
        integrity_risk: Real = 1e-7, vr 52, Tunable, unit "", min In(1.0e-15), max In(0.5), inf false,
            "Integrity risk per epoch for hpl_m and vpl_m: K_H = √(−2 ln r), K_V = Φ⁻¹(1 − r/2) (README, Integrity). 1e-15 to 0.5: a probability, with K finite at both ends.";
        truth_from_inputs: Boolean = false, vr 60, Fixed, unit "", min Free, max Free, inf false,
            "Take the true body specific force and angular rate from the truth_* inputs.";
        truth_trajectory: Integer = 0, vr 61, Fixed, unit "", min In(0.0), max In(1.0), inf false,
            "Built-in truth when not from inputs: 0 = stationary (study), 1 = level coordinated turn.";
        turn_speed_mps: Real = 60.0, vr 62, Fixed, unit "m/s", min In(0.0), max In(400.0), inf false,
            "Coordinated turn: constant ground speed (m/s).";
        turn_rate_dps: Real = 3.0, vr 63, Fixed, unit "deg/s", min In(-30.0), max In(30.0), inf false,
            "Coordinated turn: heading rate (°/s), positive to the right; 3 °/s is a standard-rate turn.";
        turn_heading_deg: Real = 0.0, vr 64, Fixed, unit "deg", min In(-360.0), max In(360.0), inf false,
            "Coordinated turn: initial true heading (deg).";
        noise_model: Integer = 0, vr 70, Fixed, unit "", min In(0.0), max In(1.0), inf false,
            "IMU noise parameterisation: 0 = the study's Table 2 (gyro_gm_*, gyro_white_dps, accel_gm_*, accel_white_g; default), 1 = datasheet terms (gyro_arw_deg_rth … accel_bias_corr_time_s), converted as in crates/inscoast/src/imu_spec.rs.";
        gyro_arw_deg_rth: Real = 0.48, vr 71, Fixed, unit "deg/rth", min In(0.0), max In(60.0), inf false,
            "Datasheet gyro angle random walk N (°/√h), the white rate noise; used when noise_model = 1. Default: ADIS16470 preset. Max 60 °/√h = 1 °/s/√Hz, far beyond any MEMS gyro.";
        gyro_bias_instability_dph: Real = 8.0, vr 72, Fixed, unit "deg/h", min In(0.0), max In(3600.0), inf false,
            "Datasheet gyro bias instability (°/h), read as bias_instability_convention says; modelled as a first-order Gauss–Markov bias; noise_model = 1. Default: ADIS16470 preset. Max 3600 °/h = 1 °/s.";
        gyro_bias_corr_time_s: Real = 100.0, vr 73, Fixed, unit "s", min In(0.001), max In(1.0e6), inf false,
            "Correlation time T (s) of the gyro Gauss–Markov bias that stands for the bias instability; its Allan peak sits at 1.89 T; noise_model = 1. 1 ms (as gyro_gm_tau_s) to 1e6 s (11.6 days).";
        gyro_rrw_deg_h_rth: Real = 0.0, vr 74, Fixed, unit "deg/h/rth", min In(0.0), max In(1000.0), inf false,
            "Datasheet gyro rate random walk K (°/h/√h), the Allan +½ slope; noise_model = 1 (with noise_model = 1, gyro_rrw_dps_per_rts must stay 0). Max 1000 °/h/√h.";
        accel_vrw_mps_rth: Real = 0.037, vr 75, Fixed, unit "m/s/rth", min In(0.0), max In(6.0), inf false,
            "Datasheet accelerometer velocity random walk (m/s/√h), the white specific-force noise; noise_model = 1. Default: ADIS16470 preset. Max 6 m/s/√h ≈ 10 mg/√Hz.";
        accel_bias_instability_ug: Real = 13.0, vr 76, Fixed, unit "ug", min In(0.0), max In(1.0e5), inf false,
            "Datasheet accelerometer bias instability (µg), read as bias_instability_convention says; a first-order Gauss–Markov bias; noise_model = 1. Default: ADIS16470 preset. Max 1e5 µg = 0.1 g.";
        accel_bias_corr_time_s: Real = 100.0, vr 77, Fixed, unit "s", min In(0.001), max In(1.0e6), inf false,
            "Correlation time T (s) of the accelerometer Gauss–Markov bias; noise_model = 1. 1 ms to 1e6 s.";
        bias_instability_convention: Integer = 0, vr 78, Fixed, unit "", min In(0.0), max In(1.0), inf false,
            "How a datasheet's bias instability is read: 0 = the Allan-deviation floor itself (default; ADI, Xsens practice), 1 = the IEEE Std 952 flicker coefficient B, floor = 0.664·B.";
    }
    inputs {
        gnss_available: Boolean = false, vr 100, Discrete, unit "", min Free, max Free,
            "GNSS available: while true the INS is re-initialised from truth plus fresh Table 1 errors at each communication point; coasting starts when it turns false.";
        truth_fx_mps2: Real = 0.0, vr 101, Continuous, unit "m/s2", min In(-1000.0), max In(1000.0),
            "True body specific force x (m/s²), used when truth_from_inputs. Within ±1000 m/s² (±100 g), beyond any airframe.";
        truth_fy_mps2: Real = 0.0, vr 102, Continuous, unit "m/s2", min In(-1000.0), max In(1000.0),
            "True body specific force y (m/s²), used when truth_from_inputs. Within ±1000 m/s² (±100 g), beyond any airframe.";
        truth_fz_mps2: Real = -9.80665, vr 103, Continuous, unit "m/s2", min In(-1000.0), max In(1000.0),
            "True body specific force z (m/s²), used when truth_from_inputs; −g holds a level body nearly still. Within ±1000 m/s² (±100 g), beyond any airframe.";
        truth_wx_dps: Real = 0.0, vr 104, Continuous, unit "deg/s", min In(-2000.0), max In(2000.0),
            "True body angular rate x w.r.t. inertial space (°/s), used when truth_from_inputs. Within ±2000 °/s, the widest MEMS gyro range.";
        truth_wy_dps: Real = 0.0, vr 105, Continuous, unit "deg/s", min In(-2000.0), max In(2000.0),
            "True body angular rate y (°/s), used when truth_from_inputs. Within ±2000 °/s, the widest MEMS gyro range.";
        truth_wz_dps: Real = 0.0, vr 106, Continuous, unit "deg/s", min In(-2000.0), max In(2000.0),
            "True body angular rate z (°/s), used when truth_from_inputs. Within ±2000 °/s, the widest MEMS gyro range.";
    }
    outputs {
        pos_err_n_m: Real, vr 200, Continuous, unit "m", "INS − truth position error, north (m).";
        pos_err_e_m: Real, vr 201, Continuous, unit "m", "INS − truth position error, east (m).";
        pos_err_d_m: Real, vr 202, Continuous, unit "m", "INS − truth position error, down (m).";
        pos_err_h_m: Real, vr 203, Continuous, unit "m", "Horizontal position error magnitude (m).";
        vel_err_n_mps: Real, vr 204, Continuous, unit "m/s", "Velocity error, north (m/s).";
        vel_err_e_mps: Real, vr 205, Continuous, unit "m/s", "Velocity error, east (m/s).";
        vel_err_d_mps: Real, vr 206, Continuous, unit "m/s", "Velocity error, down (m/s).";
        att_err_roll_deg: Real, vr 207, Continuous, unit "deg", "Roll of the error rotation q_ins·q_truth⁻¹ (deg).";
        att_err_pitch_deg: Real, vr 208, Continuous, unit "deg", "Pitch of the error rotation (deg).";
        att_err_yaw_deg: Real, vr 209, Continuous, unit "deg", "Yaw of the error rotation (deg).";
        coast_time_s: Real, vr 210, Continuous, unit "s", "Time since GNSS was lost (s).";
        sigma_h_m: Real, vr 211, Continuous, unit "m", "Covariance companion: predicted horizontal RMS error sqrt(σN²+σE²) (m). Refers to the companion's grid: the last point at or before now of a grid that starts when coasting starts and is spaced by the whole number of IMU samples nearest below 1 s (in the coordinated turn at most 3° of heading).";
        sigma_v_m: Real, vr 212, Continuous, unit "m", "Covariance companion: predicted vertical 1σ (m). Refers to the companion's grid: the last point at or before now of a grid that starts when coasting starts and is spaced by the whole number of IMU samples nearest below 1 s (in the coordinated turn at most 3° of heading).";
        p_hal_exceeded: Real, vr 213, Continuous, unit "", "Covariance companion: probability that the horizontal error exceeds hal_m. Refers to the companion's grid: the last point at or before now of a grid that starts when coasting starts and is spaced by the whole number of IMU samples nearest below 1 s (in the coordinated turn at most 3° of heading). Evaluated when read.";
        ins_latitude_deg: Real, vr 214, Continuous, unit "deg", "INS latitude (deg).";
        ins_longitude_deg: Real, vr 215, Continuous, unit "deg", "INS longitude (deg).";
        ins_height_m: Real, vr 216, Continuous, unit "m", "INS height (m).";
        hal_exceeded: Boolean, vr 220, Discrete, unit "", "Horizontal error has exceeded hal_m since coasting began (latched).";
        val_exceeded: Boolean, vr 221, Discrete, unit "", "Vertical error has exceeded val_m since coasting began (latched).";
        hpl_m: Real, vr 230, Continuous, unit "m", "Covariance companion: horizontal protection level K_H·d_major at integrity_risk (RTCA DO-229 App. J form) (m). Refers to the companion's grid: the last point at or before now of a grid that starts when coasting starts and is spaced by the whole number of IMU samples nearest below 1 s (in the coordinated turn at most 3° of heading). Evaluated when read.";
        vpl_m: Real, vr 231, Continuous, unit "m", "Covariance companion: vertical protection level K_V·σ_D at integrity_risk (m). Refers to the companion's grid: the last point at or before now of a grid that starts when coasting starts and is spaced by the whole number of IMU samples nearest below 1 s (in the coordinated turn at most 3° of heading). Evaluated when read.";
        p_val_exceeded: Real, vr 232, Continuous, unit "", "Covariance companion: probability that the vertical error exceeds val_m. Refers to the companion's grid: the last point at or before now of a grid that starts when coasting starts and is spaced by the whole number of IMU samples nearest below 1 s (in the coordinated turn at most 3° of heading). Evaluated when read.";
    }
}
