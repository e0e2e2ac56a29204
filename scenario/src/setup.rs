//! A scenario as a record stores it: enough to build the very same coordinator
//! again (`sim replay`) — the scenario's text and file, and what a command line
//! changed on top of it (the simulated network, the command validity).

use std::collections::BTreeMap;
use std::path::Path;

use crate::{NetworkToml, Scenario, ScenarioError};

/// Name of the MCAP metadata record that holds a coordinator's set-up.
pub const SETUP_METADATA: &str = "coop.setup";

impl Scenario {
    /// The set-up as metadata (string keys and values).
    pub fn setup_metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("scenario_file".into(), self.file.display().to_string());
        m.insert("scenario_toml".into(), self.source.clone());
        m.insert(
            "network".into(),
            toml::to_string(&self.network).expect("the network section serialises"),
        );
        m.insert(
            "command_validity_s".into(),
            self.agent.command_validity.to_string(),
        );
        m
    }

    /// The scenario a record's set-up describes.
    pub fn from_setup_metadata(m: &BTreeMap<String, String>) -> Result<Self, ScenarioError> {
        let missing = |key: &str| ScenarioError {
            file: Path::new(SETUP_METADATA).to_path_buf(),
            field: Some(key.into()),
            reason: "missing from the record's set-up".into(),
        };
        let get = |key: &str| m.get(key).ok_or_else(|| missing(key));
        let file = Path::new(get("scenario_file")?);
        let mut s = Scenario::parse(get("scenario_toml")?, file)?;
        let bad = |field: &str, reason: String| ScenarioError {
            file: file.to_path_buf(),
            field: Some(field.into()),
            reason,
        };
        s.network = toml::from_str::<NetworkToml>(get("network")?)
            .map_err(|e| bad("network", format!("in the record's set-up: {e}")))?;
        s.agent.command_validity = get("command_validity_s")?.parse().map_err(|e| {
            bad(
                "agent.command_validity",
                format!("in the record's set-up: {e}"),
            )
        })?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LinkToml;

    #[test]
    fn a_set_up_comes_back_with_its_overrides() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/scenarios/two-arm-carry.toml"
        );
        let mut s = Scenario::load(path).unwrap();
        s.network.up = LinkToml {
            delay: 0.0021,
            loss: 0.05,
            ..LinkToml::default()
        };
        s.agent.command_validity = 0.0042;
        let back = Scenario::from_setup_metadata(&s.setup_metadata()).unwrap();
        assert_eq!(back.network, s.network);
        assert_eq!(back.agent.command_validity, 0.0042);
        assert_eq!(back.command_validity_ns(), s.command_validity_ns());
        assert_eq!(back.name, s.name);
        let mut m = s.setup_metadata();
        m.remove("network");
        let e = Scenario::from_setup_metadata(&m).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("network"));
    }
}
