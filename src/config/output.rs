use serde::{Deserialize, Serialize};

use super::{ConfigError, Validator};

/// What a run writes besides its verdict.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Write every k-th tick to `timeseries.csv`.
    #[serde(default = "default_every")]
    pub every: u64,
}

impl Default for OutputSection {
    fn default() -> Self {
        Self {
            every: default_every(),
        }
    }
}

fn default_every() -> u64 {
    10
}

impl OutputSection {
    pub(super) fn validate(&self, v: &Validator) -> Result<(), ConfigError> {
        if self.every == 0 {
            return Err(v.invalid(field!(self.every).0, "must be at least 1"));
        }
        Ok(())
    }
}
