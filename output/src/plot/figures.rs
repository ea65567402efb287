//! The figures of a run, each a function of the run's data drawn with the toolkit
//! (`super::draw`) on any plotters backend (PNG and SVG): what each shows, its title, panels,
//! legend and colours.

mod closest_approach;
mod formation;
mod time_series;
mod trajectories;

use anyhow::Result;
use plotters::prelude::*;

use super::data::RunData;
use super::draw::{Area, Look, Swatch, palette};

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

/// The look of UAV `i`'s lines against time: its colour, a dash and a marker.
fn uav_look(i: usize) -> Look {
    Look::nth(i, uav_color(i))
}

/// A legend entry per UAV, as its lines look.
fn uav_entries(data: &RunData) -> Vec<(String, Swatch)> {
    (1..=data.uavs)
        .map(|i| (format!("UAV {i}"), Swatch::Look(uav_look(i))))
        .collect()
}

/// The narrowest figure: room for the title and the status line under it.
const MIN_WIDTH: u32 = 1400;

/// The figures of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Figure {
    Trajectories,
    Formation,
    FormationError,
    FormationErrorAxes,
    AttitudeError,
    Commands,
    RotorSpeeds,
    ClosestApproach,
}

impl Figure {
    pub const ALL: [Figure; 8] = [
        Figure::Trajectories,
        Figure::Formation,
        Figure::FormationError,
        Figure::FormationErrorAxes,
        Figure::AttitudeError,
        Figure::Commands,
        Figure::RotorSpeeds,
        Figure::ClosestApproach,
    ];

    /// The file name without extension.
    pub fn stem(self) -> &'static str {
        match self {
            Figure::Trajectories => "trajectories",
            Figure::Formation => "formation",
            Figure::FormationError => "formation_error",
            Figure::FormationErrorAxes => "formation_error_xyz",
            Figure::AttitudeError => "attitude_error",
            Figure::Commands => "commands",
            Figure::RotorSpeeds => "rotor_speeds",
            Figure::ClosestApproach => "closest_approach",
        }
    }

    /// Whether `data` has what the figure shows: every figure but `closest_approach`, which
    /// needs two UAVs (and, from a CSV, a file with its column).
    pub fn drawable(self, data: &RunData) -> bool {
        match self {
            Figure::ClosestApproach => closest_approach::panel(data).is_some(),
            _ => true,
        }
    }

    /// Size in pixels, for a run of `uavs` UAVs (the small multiples grow with the swarm).
    pub fn size(self, uavs: usize) -> (u32, u32) {
        match self {
            Figure::FormationErrorAxes => (1400, 1100),
            Figure::Commands => {
                let (cols, blocks) = time_series::command_grid(uavs);
                // At least as wide as the title and status line of a small swarm.
                (
                    (160 + 330 * cols as u32).max(MIN_WIDTH),
                    100 + 4 * 240 * blocks as u32,
                )
            }
            Figure::RotorSpeeds => {
                let (cols, rows) = time_series::rotor_grid(uavs);
                (
                    (420 + 520 * cols as u32).max(MIN_WIDTH),
                    100 + 380 * rows as u32,
                )
            }
            Figure::Trajectories => (1400, 1100),
            Figure::Formation => (1800, 1000),
            Figure::FormationError | Figure::ClosestApproach => (1400, 850),
            Figure::AttitudeError => (1400, 1100),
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
            Figure::FormationErrorAxes => time_series::formation_error_axes(cx, root),
            Figure::AttitudeError => time_series::attitude_error(cx, root),
            Figure::Commands => time_series::commands(cx, root),
            Figure::RotorSpeeds => time_series::rotor_speeds(cx, root),
            Figure::ClosestApproach => closest_approach::draw(cx, root),
        }
    }
}
