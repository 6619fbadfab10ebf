//! Which simulated plant a job runs on: the default, a TOML file, or the default with dotted
//! overrides (`thermal.ambient_c = 30`), as studies vary it.

use smarod_sim_plant::{DEFAULT_TOML, PlantConfig, PlantError, SimPlant};

use crate::{JobError, JobResult};

/// A simulated plant's configuration and how the run log names it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlantSpec {
    /// The configuration.
    pub config: PlantConfig,
    /// What the run log records as `plant_config` (the file, or the overrides); `None` for
    /// the built-in default.
    pub source: Option<String>,
}

impl PlantSpec {
    /// The plant of a TOML file (`None`: the built-in default).
    pub fn load(path: Option<&std::path::Path>) -> JobResult<Self> {
        let config = PlantConfig::load(path).map_err(|e| match path {
            Some(p) => JobError::bad("plant_config", format!("{}: {e}", p.display())),
            None => JobError::bad("plant_config", format!("(default): {e}")),
        })?;
        Ok(Self {
            config,
            source: path.map(|p| p.display().to_string()),
        })
    }

    /// Refuses a `[robot] load_profile` for `job`, which places its own loads. The profile is
    /// a drawing's load over time, counted from the drawing's first cycle, and only `track`
    /// and `task pick-and-track` run it so; anywhere else the plant would run it from its own start and overwrite the
    /// loads the job puts on (a weighing's masses) without a word.
    pub fn refuse_load_profile(&self, job: &str) -> JobResult<()> {
        match &self.config.robot.load_profile {
            Some(text) => Err(JobError::bad(
                "plant_config",
                format!(
                    "[robot] load_profile = \"{text}\" is a drawing's load over time, which \
                     only `smarod track` and `smarod task pick-and-track` run; {job} places its own loads: remove it"
                ),
            )),
            None => Ok(()),
        }
    }

    /// The default plant with `overrides` (dotted TOML keys, `thermal.ambient_c`) replaced.
    /// A key the default configuration does not have is refused, naming it.
    pub fn with_overrides(overrides: &[(String, toml::Value)]) -> JobResult<Self> {
        let mut table: toml::Table = DEFAULT_TOML
            .parse()
            .map_err(|e| JobError::Runtime(format!("the default plant TOML: {e}")))?;
        for (key, value) in overrides {
            set_dotted(&mut table, key, value.clone())?;
        }
        let text = toml::to_string(&table)
            .map_err(|e| JobError::Runtime(format!("plant overrides: {e}")))?;
        let config = PlantConfig::from_toml(&text)
            .map_err(|e| JobError::bad("plant_config", format!("overrides: {e}")))?;
        let source = (!overrides.is_empty()).then(|| {
            overrides
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        });
        Ok(Self { config, source })
    }

    /// A fresh plant with this configuration and noise seed.
    pub fn plant(&self, seed: u64) -> JobResult<SimPlant> {
        SimPlant::new(self.config.clone(), seed).map_err(plant_error)
    }
}

/// Sets `key` (dotted) in `table`; the key must exist. An integer given for a float is
/// taken as that float.
fn set_dotted(table: &mut toml::Table, key: &str, value: toml::Value) -> JobResult<()> {
    let unknown = || {
        JobError::bad(
            "plant_config",
            format!(
                "key '{key}' is unknown: the default plant has no such setting (see `smarod plant-config`)"
            ),
        )
    };
    let mut parts = key.split('.').peekable();
    let mut here = table;
    while let Some(part) = parts.next() {
        if parts.peek().is_none() {
            let slot = here.get_mut(part).ok_or_else(unknown)?;
            if slot.is_table() {
                return Err(JobError::bad(
                    "plant_config",
                    format!("key '{key}' is a table, not a setting"),
                ));
            }
            *slot = match (&*slot, value) {
                (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
                (old, new) if std::mem::discriminant(old) != std::mem::discriminant(&new) => {
                    return Err(JobError::bad(
                        "plant_config",
                        format!(
                            "key '{key}' = {new}: expected a {} like the default {old}",
                            old.type_str()
                        ),
                    ));
                }
                (_, new) => new,
            };
            return Ok(());
        }
        here = here
            .get_mut(part)
            .and_then(|v| v.as_table_mut())
            .ok_or_else(unknown)?;
    }
    Err(unknown())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_override_changes_the_setting_and_an_unknown_key_is_named() {
        let base = PlantSpec::with_overrides(&[]).unwrap();
        assert_eq!(base.config, PlantConfig::default());
        assert_eq!(base.source, None);
        let warm =
            PlantSpec::with_overrides(&[("thermal.ambient_c".into(), toml::Value::Integer(30))])
                .unwrap();
        assert_ne!(warm.config, base.config);
        assert_eq!(warm.source.as_deref(), Some("thermal.ambient_c = 30"));
        let e = PlantSpec::with_overrides(&[("thermal.ambient".into(), toml::Value::Float(30.0))])
            .unwrap_err()
            .to_string();
        assert!(e.contains("'thermal.ambient' is unknown"), "{e}");
        let e = PlantSpec::with_overrides(&[("thermal".into(), toml::Value::Float(30.0))])
            .unwrap_err()
            .to_string();
        assert!(e.contains("is a table"), "{e}");
    }
}

/// Maps a plant error: bad configurations are input errors, failures of the rod are runtime.
pub(crate) fn plant_error(e: PlantError) -> JobError {
    match e {
        PlantError::Rod { .. } => JobError::Runtime(e.to_string()),
        _ => JobError::BadInput(e.to_string()),
    }
}

/// How the simulated plant's own rod model fared in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct PlantRod {
    /// Rod solves.
    pub solves: u64,
    /// Solves that failed (the plant kept its last shape).
    pub failures: u64,
}

impl PlantRod {
    pub(crate) fn of(plant: &SimPlant) -> Self {
        let s = plant.state();
        Self {
            solves: s.rod_solves,
            failures: s.rod_failures,
        }
    }
}
