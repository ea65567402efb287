//! The figures of a run, each a function of the run's data drawn with the toolkit
//! (`super::draw`) on any plotters backend (PNG and SVG): what each shows, its title, panels,
//! legend and colours.

mod formation;
mod time_series;
mod trajectories;

use anyhow::Result;
use plotters::prelude::*;

use super::data::RunData;
use super::draw::{Area, Swatch, palette};

/// The leader's colour.
const LEADER: RGBColor = RGBColor(0, 0, 0);

/// The colour of UAV `i` (1-based), the same in every figure.
fn uav_color(i: usize) -> RGBColor {
    palette(i)
}

/// What a figure is drawn from, and for which kind of file.
pub struct Cx<'a> {
    pub data: &'a RunData,
    /// Drawing a bitmap (rather than SVG): see [`super::draw::Stroke`].
    pub png: bool,
}

/// A legend entry per UAV, in its colour.
fn uav_entries(data: &RunData) -> Vec<(String, Swatch)> {
    (1..=data.uavs)
        .map(|i| (format!("UAV {i}"), Swatch::Line(uav_color(i))))
        .collect()
}

/// The six figures of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Figure {
    Trajectories,
    Formation,
    FormationError,
    AttitudeError,
    Commands,
    RotorSpeeds,
}

impl Figure {
    pub const ALL: [Figure; 6] = [
        Figure::Trajectories,
        Figure::Formation,
        Figure::FormationError,
        Figure::AttitudeError,
        Figure::Commands,
        Figure::RotorSpeeds,
    ];

    /// The file name without extension.
    pub fn stem(self) -> &'static str {
        match self {
            Figure::Trajectories => "trajectories",
            Figure::Formation => "formation",
            Figure::FormationError => "formation_error",
            Figure::AttitudeError => "attitude_error",
            Figure::Commands => "commands",
            Figure::RotorSpeeds => "rotor_speeds",
        }
    }

    /// Size in pixels.
    pub fn size(self) -> (u32, u32) {
        match self {
            Figure::Trajectories => (1400, 1100),
            Figure::Formation => (1800, 1000),
            Figure::FormationError => (1400, 850),
            Figure::AttitudeError => (1400, 1100),
            Figure::Commands => (1400, 1300),
            Figure::RotorSpeeds => (1600, 1050),
        }
    }

    pub fn draw<DB>(self, cx: &Cx, root: &Area<DB>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        match self {
            Figure::Trajectories => trajectories::draw(cx, root),
            Figure::Formation => formation::draw(cx, root),
            Figure::FormationError => time_series::formation_error(cx, root),
            Figure::AttitudeError => time_series::attitude_error(cx, root),
            Figure::Commands => time_series::commands(cx, root),
            Figure::RotorSpeeds => time_series::rotor_speeds(cx, root),
        }
    }
}
