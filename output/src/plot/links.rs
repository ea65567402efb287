//! `plots/links.png` and `.svg` (runs with `[links]`): when each edge carried, and how old the
//! data the agents used was, over the run.
//!
//! The run is cut into [`BINS`] equal stretches of time (memory does not grow with the run):
//! per edge the share of its ticks up (switching, range), drawn as a strip per edge, dark where
//! the edge carried, blank where it was down, pale where it switched within a stretch; below,
//! the age of the newest message a receiver had (the oldest over every neighbour link, the
//! mean over them, and the oldest leader link), per stretch. Every tick counts, not only the
//! recorded ones: an edge down for 3 ms is seen.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use quadswarm::Scenario;
use quadswarm::links::{LinkState, LinkTracker};

use super::draw::{Area, FONT, Look, Panel, Swatch, draw_time_panel, fmt_num, header, legend};
use crate::frame::SwarmFrame;

/// Stretches of time over the whole run.
pub const BINS: usize = 1000;

/// The figure's file names without extension.
pub const STEM: &str = "links";

const WIDTH: u32 = 1600;
/// Height (px) of an edge's strip, at most and at least.
const STRIP: [u32; 2] = [26, 6];
const AGE_PANEL: u32 = 380;

/// What one stretch of time saw.
#[derive(Debug, Clone, Copy, Default)]
struct Bin {
    ticks: u32,
    /// The ages (ms) of every neighbour link's data over the stretch's ticks: their sum,
    /// count and largest; the largest of the leader links'.
    age_sum_ms: f64,
    age_count: u64,
    age_max_ms: Option<f64>,
    leader_age_max_ms: Option<f64>,
}

/// Collects the figure's data from the frames, every tick.
pub struct LinkFigure {
    /// The graph's edges, as the frames' link state numbers them.
    edges: Vec<(usize, usize)>,
    dt: f64,
    ticks_per_bin: u64,
    bins: Vec<Bin>,
    /// `up[e * BINS + b]`: ticks edge `e` was up in stretch `b`.
    up: Vec<u32>,
    last_tick: Option<u64>,
}

impl LinkFigure {
    /// `None` when the scenario has no `[links]`.
    pub fn new(scenario: &Scenario) -> Option<Self> {
        let edges = LinkTracker::new(scenario.link_models()?, &scenario.graph)
            .edges()
            .to_vec();
        let n = edges.len();
        Some(Self {
            ticks_per_bin: scenario.ticks.div_ceil(BINS as u64).max(1),
            edges,
            dt: scenario.dt(),
            bins: vec![Bin::default(); BINS],
            up: vec![0; n * BINS],
            last_tick: None,
        })
    }

    /// Takes the frame's link state (none: the driver did not follow the links).
    pub fn record(&mut self, frame: &SwarmFrame) {
        let Some(tracker) = frame.links else {
            return;
        };
        let state = tracker.state();
        let b = ((frame.tick / self.ticks_per_bin) as usize).min(BINS - 1);
        take(&mut self.bins[b], &mut self.up, b, state, self.dt);
        self.last_tick = Some(frame.tick);
    }

    /// Draws `<out_dir>/plots/links.png` and `.svg`; the files written (none before a tick).
    pub fn draw(&self, out_dir: &Path, title: &str) -> Result<Vec<PathBuf>> {
        let Some(last) = self.last_tick else {
            return Ok(Vec::new());
        };
        super::register_font()?;
        let dir = out_dir.join("plots");
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create the folder {}", dir.display()))?;
        let used = ((last / self.ticks_per_bin) as usize + 1).min(BINS);
        let data = self.figure_data(used);
        let size = size(self.edges.len());
        let png = dir.join(format!("{STEM}.png"));
        let svg = dir.join(format!("{STEM}.svg"));
        {
            let root = BitMapBackend::new(&png, size).into_drawing_area();
            data.draw(&root, title, true)
                .with_context(|| format!("cannot draw {}", png.display()))?;
            root.present()
                .with_context(|| format!("cannot write {}", png.display()))?;
        }
        {
            let root = SVGBackend::new(&svg, size).into_drawing_area();
            data.draw(&root, title, false)
                .with_context(|| format!("cannot draw {}", svg.display()))?;
            root.present()
                .with_context(|| format!("cannot write {}", svg.display()))?;
        }
        Ok(vec![png, svg])
    }

    fn figure_data(&self, used: usize) -> FigureData {
        let span = self.ticks_per_bin as f64 * self.dt;
        let edges = self.edges.len();
        let share = (0..edges)
            .map(|e| {
                (0..used)
                    .map(|b| {
                        let n = self.bins[b].ticks;
                        (n > 0).then(|| f64::from(self.up[e * BINS + b]) / f64::from(n))
                    })
                    .collect()
            })
            .collect();
        let nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
        let bins = &self.bins[..used];
        let total_up: u64 = (0..edges)
            .flat_map(|e| (0..used).map(move |b| (e, b)))
            .map(|(e, b)| u64::from(self.up[e * BINS + b]))
            .sum();
        let total_ticks: u64 = bins.iter().map(|b| u64::from(b.ticks)).sum();
        let (sum, count) = bins
            .iter()
            .fold((0.0, 0u64), |(s, c), b| (s + b.age_sum_ms, c + b.age_count));
        FigureData {
            labels: self
                .edges
                .iter()
                .map(|&(a, b)| format!("{}-{}", a + 1, b + 1))
                .collect(),
            t: (0..used).map(|b| (b as f64 + 0.5) * span).collect(),
            span,
            share,
            age_max: bins.iter().map(|b| nan(b.age_max_ms)).collect(),
            age_mean: bins
                .iter()
                .map(|b| (b.age_count > 0).then(|| b.age_sum_ms / b.age_count as f64))
                .map(nan)
                .collect(),
            leader_age_max: bins.iter().map(|b| nan(b.leader_age_max_ms)).collect(),
            up_share: (edges > 0 && total_ticks > 0)
                .then(|| total_up as f64 / (edges as u64 * total_ticks) as f64),
            mean_age: (count > 0).then(|| sum / count as f64),
        }
    }
}

/// Adds one tick's `state` to stretch `b`.
fn take(bin: &mut Bin, up: &mut [u32], b: usize, state: &LinkState, dt: f64) {
    bin.ticks += 1;
    for (e, &is_up) in state.up.iter().enumerate() {
        up[e * BINS + b] += u32::from(is_up);
    }
    let ms = |age: u64| age as f64 * dt * 1e3;
    let max = |m: &mut Option<f64>, x: f64| *m = Some(m.map_or(x, |m: f64| m.max(x)));
    for age in state.age.iter().flatten() {
        bin.age_sum_ms += ms(*age);
        bin.age_count += 1;
        max(&mut bin.age_max_ms, ms(*age));
    }
    for age in state.leader_age.iter().flatten() {
        max(&mut bin.leader_age_max_ms, ms(*age));
    }
}

/// The figure's size for `edges` strips.
fn size(edges: usize) -> (u32, u32) {
    let strip = (1200 / edges.max(1) as u32).clamp(STRIP[1], STRIP[0]);
    (WIDTH, 100 + 90 + strip * edges.max(1) as u32 + AGE_PANEL)
}

/// What the figure draws, per stretch.
struct FigureData {
    labels: Vec<String>,
    /// The middle of each stretch (s), and its length.
    t: Vec<f64>,
    span: f64,
    /// Per edge, per stretch, the share of ticks up (`None`: no tick).
    share: Vec<Vec<Option<f64>>>,
    age_max: Vec<f64>,
    age_mean: Vec<f64>,
    leader_age_max: Vec<f64>,
    up_share: Option<f64>,
    mean_age: Option<f64>,
}

const UP: RGBColor = RGBColor(44, 120, 60);

fn oldest_look() -> Look {
    Look::nth(1, super::draw::palette(4))
}
fn mean_look() -> Look {
    Look::nth(2, super::draw::palette(1))
}
fn leader_look() -> Look {
    Look::nth(3, RGBColor(20, 20, 20))
}

impl FigureData {
    fn status(&self) -> String {
        let up = self.up_share.map_or_else(
            || "no edge".to_owned(),
            |s| {
                format!(
                    "edges up {} % of the time",
                    fmt_num((s * 1000.0).round() / 10.0)
                )
            },
        );
        let age = self.mean_age.map_or_else(
            || "no message received".to_owned(),
            |a| {
                format!(
                    "mean age of the newest messages received {} ms",
                    fmt_num((a * 10.0).round() / 10.0)
                )
            },
        );
        format!("{up}; {age}")
    }

    fn draw<DB>(&self, root: &Area<DB>, title: &str, png: bool) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let body = header(root, title, &self.status())?;
        let plots = legend(
            &body,
            &[
                ("edge up".to_owned(), Swatch::Patch(UP)),
                (
                    "oldest neighbour data".to_owned(),
                    Swatch::Look(oldest_look()),
                ),
                ("mean neighbour data".to_owned(), Swatch::Look(mean_look())),
                ("oldest leader data".to_owned(), Swatch::Look(leader_look())),
            ],
        )?;
        let (_, h) = plots.dim_in_pixel();
        let (strips, ages) = plots.split_vertically(h.saturating_sub(AGE_PANEL));
        self.draw_strips(&strips)?;
        let mut p = Panel::new(
            &self.t,
            "age (ms)",
            vec![
                (&self.age_max, oldest_look()),
                (&self.age_mean, mean_look()),
                (&self.leader_age_max, leader_look()),
            ],
        );
        p.x_desc = true;
        p.caption = Some(format!(
            "age of the newest message each receiver has, per {} s",
            fmt_num(self.span)
        ));
        draw_time_panel(png, &ages, &p)
    }

    /// One strip per edge, a rectangle per stretch shaded by the share of its ticks up.
    fn draw_strips<DB>(&self, area: &Area<DB>) -> Result<()>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let n = self.labels.len().max(1);
        let end = self.t.last().map_or(1.0, |t| t + 0.5 * self.span);
        let mut chart = ChartBuilder::on(area)
            .margin_top(8)
            .margin_left(10)
            .margin_right(24)
            .x_label_area_size(34)
            .y_label_area_size(100)
            .caption("when each edge carried", (FONT, 19))
            .build_cartesian_2d(0.0..end, 0.0..n as f64)?;
        let labels = self.labels.clone();
        let label = move |y: &f64| {
            let k = y.floor() as usize;
            // Strip k (from the top) is edge k; labels at the strips' middles only.
            if (y - y.floor() - 0.5).abs() < 1e-9 && k < labels.len() {
                labels[labels.len() - 1 - k].clone()
            } else {
                String::new()
            }
        };
        let strip_px = area.dim_in_pixel().1 / n as u32;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(if strip_px >= 12 { 2 * n + 1 } else { 0 })
            .y_label_formatter(&label)
            .y_desc("edge")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 17))
            .x_label_formatter(&|v| fmt_num(*v))
            .bold_line_style(BLACK.mix(0.12))
            .light_line_style(BLACK.mix(0.04))
            .draw()?;
        let rects = self.share.iter().enumerate().flat_map(|(e, shares)| {
            let row = (n - 1 - e) as f64;
            shares.iter().zip(&self.t).filter_map(move |(s, t)| {
                let s = (*s)?;
                (s > 0.0).then(|| {
                    let colour = UP.mix(0.25 + 0.75 * s);
                    Rectangle::new(
                        [
                            (t - 0.5 * self.span, row + 0.1),
                            (t + 0.5 * self.span, row + 0.9),
                        ],
                        colour.filled(),
                    )
                })
            })
        });
        chart.draw_series(rects)?;
        if self.labels.is_empty() {
            chart.draw_series(std::iter::once(Text::new(
                "no edges".to_owned(),
                (0.5 * end, 0.5),
                super::draw::style(18.0, BLACK, HPos::Center, VPos::Center),
            )))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadswarm::messages::{PlantState, Reference};

    fn scenario(links: &str) -> Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/paper5-calm.toml");
        let text = std::fs::read_to_string(&path).expect("paper5-calm");
        Scenario::from_toml(&format!("{text}\n{links}\n"), &path).expect("a scenario")
    }

    #[test]
    fn the_strips_show_the_share_of_ticks_up_and_the_ages_their_delays() {
        assert!(
            LinkFigure::new(&scenario("")).is_none(),
            "no [links], no figure"
        );
        // 2-3 down from 30 s to 60 s; every message 20 ms late, the leader's 50 ms.
        let s = scenario(
            "[links]\ndelay = 20\nleader = { delay = 50 }\n\
             [[links.schedule]]\nat = 30.0\nedges = [[1, 2], [3, 4], [4, 5], [5, 1]]\n\
             [[links.schedule]]\nat = 60.0\nedges = [[1, 2], [2, 3], [3, 4], [4, 5], [5, 1]]",
        );
        let mut fig = LinkFigure::new(&s).expect("links");
        let states = vec![PlantState::default(); s.uavs()];
        let positions = vec![[0.0; 3]; s.uavs()];
        let reference = Reference::default();
        let mut tracker = LinkTracker::new(s.link_models().expect("links"), &s.graph);
        for tick in 0..s.ticks {
            tracker.step(tick, &positions, reference.n);
            fig.record(&SwarmFrame {
                tick,
                t: s.time(tick),
                states: &states,
                reference: &reference,
                shared: &[],
                commands: &[],
                telemetry: &[],
                closest: quadswarm::safety::Closest::NONE,
                overlapping: &[],
                links: Some(&tracker),
            });
        }
        let data = fig.figure_data(BINS);
        let e = data
            .labels
            .iter()
            .position(|l| l == "2-3")
            .expect("edge 2-3");
        let at = |t: f64| {
            let b = data.t.iter().position(|&m| m > t).expect("a stretch");
            data.share[e][b].expect("ticks")
        };
        assert_eq!((at(10.0), at(45.0), at(90.0)), (1.0, 0.0, 1.0));
        // Four of five edges for 30 of 120 s: up 1 - 30 / 600 of the edge-time.
        let up = data.up_share.expect("edges");
        assert!((up - (1.0 - 30.0 / 600.0)).abs() < 1e-3, "{up}");
        // While every edge carries, after the first 20 ms, every link's data is 20 ms old, the
        // leader's 50 ms; while 2-3 is down, what 2 and 3 hold of each other ages.
        let whole = |k: usize| data.t[k] > 1.0 && (data.t[k] < 29.0 || data.t[k] > 61.0);
        for k in (0..data.t.len()).filter(|&k| whole(k)) {
            assert!((data.age_max[k] - 20.0).abs() < 1e-9, "{}", data.t[k]);
            assert!((data.age_mean[k] - 20.0).abs() < 1e-9, "{}", data.t[k]);
            assert!((data.leader_age_max[k] - 50.0).abs() < 1e-9);
        }
        let down = data.t.iter().position(|&t| t > 59.0).expect("a stretch");
        assert!(data.age_max[down] > 28_000.0, "{}", data.age_max[down]);

        let dir = std::env::temp_dir().join(format!("qs-links-figure-{}", std::process::id()));
        let written = fig.draw(&dir, "Links: test").expect("drawn");
        assert_eq!(written.len(), 2);
        let img = image::open(&written[0]).expect("a PNG").to_rgb8();
        assert_eq!((img.width(), img.height()), size(5));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
