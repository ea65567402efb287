//! The scenario file (`configs/*.toml`): schema, defaults and validation.
//!
//! Parsing rejects unknown keys; [`Scenario::load`] then validates every value and builds the
//! communication graph, so that every later stage works on a scenario known to be well-formed.
//! Errors name the file, the key and the reason.
//!
//! One file per section of the scenario file, each holding the section's fields and the checks
//! on them (`validate`), so that a field and its check are read and changed together. The key
//! an error names is built from the field's own identifier (`field!`, `section!`) and the
//! section's place in the file, never typed by hand: it cannot drift from the serde name.

use std::fmt::Display;
use std::path::Path;

/// `(key, &value)` of a field: the key is the field's own identifier, which is its serde name
/// (no section renames a field). `field!(s.f)` reads field `f` of `s`; `field!(f)` takes a
/// binding named after its field, as `Variant { f, .. }` destructuring makes.
macro_rules! field {
    ($s:ident . $f:ident) => {
        (stringify!($f), &$s.$f)
    };
    ($f:ident) => {
        (stringify!($f), $f)
    };
}

/// `section!(v, s.f, args..)`: `s.f.validate(v', args..)` with `v'` the validator `v` scoped
/// to the key of field `f`; `section!(v, optional s.f, args..)` the same for an `Option` field,
/// where unset is valid.
macro_rules! section {
    ($v:expr, optional $s:ident . $f:ident $(, $arg:expr)*) => {
        $s.$f
            .as_ref()
            .map_or(Ok(()), |x| x.validate(&$v.at(stringify!($f)) $(, $arg)*))
    };
    ($v:expr, $s:ident . $f:ident $(, $arg:expr)*) => {
        $s.$f.validate(&$v.at(stringify!($f)) $(, $arg)*)
    };
}

mod check;
mod disturbance;
mod error;
mod file;
mod formation;
mod gains;
mod graph;
mod initial;
mod links;
mod output;
pub mod overrides;
mod remedies;
mod safety;
mod scenario;
#[cfg(test)]
mod tests;
mod trajectory;
mod vehicle;

pub use check::CheckSection;
pub use disturbance::{DisturbanceKind, DisturbanceSection};
pub use error::ConfigError;
pub use file::ScenarioFile;
pub use formation::FormationSection;
pub use gains::{AlphaDerivative, DeltaSection, Gains};
pub use graph::GraphSection;
pub use initial::InitialSection;
pub use links::{
    Burst, Delay, EdgeLink, LeaderLinks, LinksSection, MissingPolicy, PathLoss, RandomSwitching,
    ScheduleStep,
};
pub use output::OutputSection;
pub use remedies::{
    CommandFilter, DisturbanceObserver, EstimatorGains, LeaderMotionObserver,
    LeaderPositionObserver, Leakage, LinkFailsafe, MOTION_OBSERVER_MAX_GAIN_DT, PerEstimate,
    Projection, Remedies, SafetyFilter,
};
pub use safety::{EnvelopeOverride, OnCollision, SafetySection};
pub use scenario::Scenario;
pub use trajectory::{PathSpec, TrajectorySection, YawSpec};
pub use vehicle::{MixerKind, VehicleOverride, VehicleParams, VehicleSection};

/// A field's key and a reference to its value, as [`field!`] makes them.
type Field<'a, T> = (&'a str, &'a T);

/// The checks every section uses, each refusing with the file and the full key at fault. A
/// validator is scoped to one section (or subsection) of the file: `prefix` is its key, and a
/// field's key is `prefix.field`. Validation stops at the first error.
struct Validator<'a> {
    file: &'a Path,
    /// The key of the section this validator checks (empty at the file's top level).
    prefix: String,
}

impl<'a> Validator<'a> {
    /// The validator of the file's top level.
    fn new(file: &'a Path) -> Self {
        Self {
            file,
            prefix: String::new(),
        }
    }

    /// The validator of the subsection `name` (a field, or `field[k]` for a list entry).
    fn at(&self, name: impl Display) -> Self {
        Self {
            file: self.file,
            prefix: self.key(name),
        }
    }

    /// The validator of this same section with `note` added to its key, as in
    /// `vehicle (UAV 3)`: for values derived from the section rather than written in it.
    fn noted(&self, note: impl Display) -> Self {
        Self {
            file: self.file,
            prefix: format!("{} {note}", self.prefix),
        }
    }

    fn key(&self, name: impl Display) -> String {
        if self.prefix.is_empty() {
            name.to_string()
        } else {
            format!("{}.{name}", self.prefix)
        }
    }

    /// The error on field `name` of this section.
    fn invalid(&self, name: &str, reason: impl Into<String>) -> ConfigError {
        self.invalid_key(self.key(name), reason)
    }

    /// The error on this section as a whole.
    fn invalid_here(&self, reason: impl Into<String>) -> ConfigError {
        self.invalid_key(self.prefix.clone(), reason)
    }

    fn invalid_key(&self, key: String, reason: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            file: self.file.to_path_buf(),
            key,
            reason: reason.into(),
        }
    }

    fn finite(&self, (name, &x): Field<f64>) -> Result<(), ConfigError> {
        if x.is_finite() {
            Ok(())
        } else {
            Err(self.invalid(name, format!("must be a finite number, got {x}")))
        }
    }

    fn positive(&self, (name, &x): Field<f64>) -> Result<(), ConfigError> {
        self.finite((name, &x))?;
        if x > 0.0 {
            Ok(())
        } else {
            Err(self.invalid(name, format!("must be > 0, got {x}")))
        }
    }

    fn non_negative(&self, (name, &x): Field<f64>) -> Result<(), ConfigError> {
        self.finite((name, &x))?;
        if x >= 0.0 {
            Ok(())
        } else {
            Err(self.invalid(name, format!("must be >= 0, got {x}")))
        }
    }

    /// An optional value: unset is fine, a set one must be `> 0`.
    fn positive_if_set(&self, (name, x): Field<Option<f64>>) -> Result<(), ConfigError> {
        x.as_ref().map_or(Ok(()), |x| self.positive((name, x)))
    }

    fn all_finite(&self, (name, xs): Field<[f64]>) -> Result<(), ConfigError> {
        xs.iter().try_for_each(|x| self.finite((name, x)))
    }

    fn all_positive(&self, (name, xs): Field<[f64]>) -> Result<(), ConfigError> {
        xs.iter().try_for_each(|x| self.positive((name, x)))
    }

    fn all_non_negative(&self, (name, xs): Field<[f64]>) -> Result<(), ConfigError> {
        xs.iter().try_for_each(|x| self.non_negative((name, x)))
    }

    /// A per-UAV list: exactly `uavs` entries (or none, when `required` is false), all finite.
    fn per_uav<const K: usize>(
        &self,
        (name, list): Field<[[f64; K]]>,
        uavs: usize,
        required: bool,
    ) -> Result<(), ConfigError> {
        if (required || !list.is_empty()) && list.len() != uavs {
            return Err(self.invalid(
                name,
                format!("needs one entry per UAV ({uavs}), got {}", list.len()),
            ));
        }
        self.all_finite((name, list.as_flattened()))
    }
}
