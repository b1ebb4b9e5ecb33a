//! The named error sources. Each is switched on and off on its own and owns one random
//! stream, so that switching one off leaves every other source's draws unchanged.

use serde::{Deserialize, Serialize};

macro_rules! sources {
    ($( $v:ident = $name:literal, $doc:literal; )*) => {
        /// One named error source.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        pub enum Source { $( #[doc = $doc] $v, )* }

        impl Source {
            /// Every source, in stream-id order.
            pub const ALL: &'static [Source] = &[$( Source::$v, )*];

            /// Stable snake-case name (CLI, reports).
            pub fn name(self) -> &'static str {
                match self { $( Source::$v => $name, )* }
            }

            /// Inverse of [`Source::name`].
            pub fn from_name(name: &str) -> Option<Source> {
                match name { $( $name => Some(Source::$v), )* _ => None }
            }
        }
    };
}

sources! {
    InitPosition = "init_position", "Initial position error (Table 1).";
    InitVelocity = "init_velocity", "Initial velocity error (Table 1).";
    InitAttitude = "init_attitude", "Initial attitude error (Table 1).";
    GyroGaussMarkov = "gyro_gauss_markov", "Gyro first-order Gauss–Markov bias (Table 2).";
    GyroWhite = "gyro_white", "Gyro white sampling noise (Table 2).";
    AccelGaussMarkov = "accel_gauss_markov", "Accelerometer first-order Gauss–Markov bias (Table 2).";
    AccelWhite = "accel_white", "Accelerometer white sampling noise (Table 2).";
    GyroConstBias = "gyro_const_bias", "Deterministic constant gyro bias.";
    AccelConstBias = "accel_const_bias", "Deterministic constant accelerometer bias.";
    GyroTurnOn = "gyro_turn_on", "Random turn-on gyro bias.";
    AccelTurnOn = "accel_turn_on", "Random turn-on accelerometer bias.";
    GyroScaleFactor = "gyro_scale_factor", "Gyro scale-factor error.";
    AccelScaleFactor = "accel_scale_factor", "Accelerometer scale-factor error.";
    GyroMisalignment = "gyro_misalignment", "Gyro axis misalignment.";
    AccelMisalignment = "accel_misalignment", "Accelerometer axis misalignment.";
    GyroRateRandomWalk = "gyro_rate_random_walk", "Gyro rate random walk.";
    AccelRateRandomWalk = "accel_rate_random_walk", "Accelerometer bias random walk.";
}

impl Source {
    /// Stream id of the source's random numbers.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Number of sources.
pub const N_SOURCES: usize = Source::ALL.len();

/// A set of sources, as a bit mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct SourceSet(pub u32);

impl SourceSet {
    /// Every source on (each still off where its σ is zero).
    pub const ALL: SourceSet = SourceSet((1u32 << N_SOURCES) - 1);
    /// No source on.
    pub const NONE: SourceSet = SourceSet(0);

    /// Just the given sources.
    pub fn of(sources: &[Source]) -> SourceSet {
        SourceSet(sources.iter().fold(0, |m, s| m | (1 << s.index())))
    }

    /// Whether `s` is in the set.
    pub fn contains(self, s: Source) -> bool {
        self.0 & (1 << s.index()) != 0
    }

    /// The set with `s` added.
    pub fn with(self, s: Source) -> SourceSet {
        SourceSet(self.0 | (1 << s.index()))
    }

    /// The set with `s` removed.
    pub fn without(self, s: Source) -> SourceSet {
        SourceSet(self.0 & !(1 << s.index()))
    }

    /// The sources of the set, in [`Source::ALL`] order.
    pub fn iter(self) -> impl Iterator<Item = Source> {
        Source::ALL
            .iter()
            .copied()
            .filter(move |s| self.contains(*s))
    }
}

impl Default for SourceSet {
    fn default() -> Self {
        SourceSet::ALL
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for s in Source::ALL {
            assert_eq!(Source::from_name(s.name()), Some(*s));
        }
        assert_eq!(N_SOURCES, 17);
        let set = SourceSet::of(&[Source::GyroWhite, Source::InitPosition]);
        assert_eq!(set.iter().count(), 2);
        assert!(!set.without(Source::GyroWhite).contains(Source::GyroWhite));
    }
}
