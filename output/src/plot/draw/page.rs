//! The parts of a figure around its charts: the title and status header, and the legend strip.

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::look::{Look, MarkerAt, dash_path};
use super::{Area, GREY_TEXT, style};

/// Fills the background, writes the title and the run's status line; returns the rest.
pub fn header<DB>(root: &Area<DB>, title: &str, status: &str) -> Result<Area<DB>>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let cx = (w / 2) as i32;
    let height = if status.is_empty() { 52 } else { 84 };
    let (top, body) = root.split_vertically(height);
    top.draw(&Text::new(
        title.to_owned(),
        (cx, 12),
        style(28.0, BLACK, HPos::Center, VPos::Top),
    ))?;
    if !status.is_empty() {
        top.draw(&Text::new(
            status.to_owned(),
            (cx, 52),
            style(18.0, GREY_TEXT, HPos::Center, VPos::Top),
        ))?;
    }
    Ok(body)
}

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
pub enum Swatch {
    Line(RGBColor),
    /// A line's dash and marker, as the panels draw it.
    Look(Look),
    Faint(RGBColor),
    Dashed(RGBColor),
    Dot(RGBColor),
    Cross(RGBColor),
    Patch(RGBColor),
}

const LEGEND_FONT: f64 = 17.0;

/// Splits a legend strip wide enough for `entries` off the right of `body`, draws the legend
/// there and returns the rest: the legend never covers data.
pub fn legend<DB>(body: &Area<DB>, entries: &[(String, Swatch)]) -> Result<Area<DB>>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let label_style = style(LEGEND_FONT, BLACK, HPos::Left, VPos::Center);
    let mut text_w = 60;
    for (label, _) in entries {
        let (w, _) = body.estimate_text_size(label, &label_style)?;
        text_w = text_w.max(w);
    }
    let (w, _) = body.dim_in_pixel();
    let strip = (56 + text_w + 20).min(w / 3);
    let (rest, area) = body.split_horizontally(w - strip);
    let mut y = 24;
    for (label, swatch) in entries {
        match *swatch {
            Swatch::Line(c) => {
                area.draw(&PathElement::new(vec![(10, y), (46, y)], c.stroke_width(3)))?
            }
            Swatch::Look(look) => {
                for part in dash_path(&[(8, y), (48, y)], look.dash) {
                    area.draw(&PathElement::new(part, look.color.stroke_width(3)))?;
                }
                area.draw(&MarkerAt::new((28, y), look, 11))?;
            }
            Swatch::Faint(c) => {
                area.draw(&PathElement::new(vec![(10, y), (46, y)], c.stroke_width(2)))?
            }
            Swatch::Dashed(c) => {
                for k in 0..3 {
                    let x0 = 10 + 13 * k;
                    area.draw(&PathElement::new(
                        vec![(x0, y), (x0 + 8, y)],
                        c.stroke_width(2),
                    ))?;
                }
            }
            Swatch::Dot(c) => area.draw(&Circle::new((28, y), 6, c.filled()))?,
            Swatch::Cross(c) => area.draw(&Cross::new((28, y), 7, c.stroke_width(2)))?,
            Swatch::Patch(c) => area.draw(&Rectangle::new(
                [(10, y - 9), (46, y + 9)],
                c.mix(0.18).filled(),
            ))?,
        }
        area.draw(&Text::new(label.clone(), (56, y), label_style.clone()))?;
        y += 30;
    }
    Ok(rest)
}
