//! The study's scenarios: which error sources a campaign simulates together, and the
//! configuration of a parameter set restricted to them.

use super::*;

/// A named set of error sources simulated together.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Scenario {
    /// Stable snake-case name (CLI, file names).
    pub name: String,
    /// Human-readable label (tables, figure legends).
    pub label: String,
    /// The error sources switched on; the others are zero.
    pub sources: SourceSet,
}

impl Scenario {
    /// A scenario of the given name, label and sources.
    pub fn new(name: &str, label: &str, sources: SourceSet) -> Self {
        Self {
            name: name.into(),
            label: label.into(),
            sources,
        }
    }

    /// The study's six scenarios: all sources together, then each study source alone
    /// (initial velocity, accelerometers = Gauss–Markov + white, initial attitude, gyros =
    /// Gauss–Markov + white, initial position).
    pub fn study() -> Vec<Scenario> {
        use Source::*;
        vec![
            Scenario::new("all", "all sources", SourceSet::ALL),
            Scenario::new(
                "init_velocity",
                "initial velocity",
                SourceSet::of(&[InitVelocity]),
            ),
            Scenario::new(
                "accelerometers",
                "accelerometers",
                SourceSet::of(&[AccelGaussMarkov, AccelWhite]),
            ),
            Scenario::new(
                "init_attitude",
                "initial attitude",
                SourceSet::of(&[InitAttitude]),
            ),
            Scenario::new(
                "gyros",
                "gyros",
                SourceSet::of(&[GyroGaussMarkov, GyroWhite]),
            ),
            Scenario::new(
                "init_position",
                "initial position",
                SourceSet::of(&[InitPosition]),
            ),
        ]
    }

    /// A scenario by name: one of [`Scenario::study`]'s names, or a [`Source`] name.
    pub fn by_name(name: &str) -> Option<Scenario> {
        Scenario::study()
            .into_iter()
            .find(|s| s.name == name)
            .or_else(|| {
                Source::from_name(name)
                    .map(|s| Scenario::new(s.name(), s.name(), SourceSet::of(&[s])))
            })
    }
}

/// A [`ModelConfig`] of `p` restricted to `scenario`'s sources (full Earth model, no defect).
pub fn scenario_config(
    p: &model_description::Parameters,
    scenario: &Scenario,
) -> Result<Arc<ModelConfig>, ValueError> {
    ModelConfig::with_options(p, scenario.sources, Default::default()).map(Arc::new)
}
