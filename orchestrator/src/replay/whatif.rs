//! `replay --set`: a role with changed settings, open loop: fed the run's recorded inputs
//! (which did not react to it), and what it sends drawn against what the run recorded.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use quadswarm::Scenario;
use quadswarm::wiring::{ProcessId, Topic};

use super::format::Sent;
use super::read::Recording;
use super::tick::TickMessages;
use super::{Observer, ReplayArgs, replay_role};
use crate::plot::whatif::WhatIfSignal;

/// One drawn signal: its name and how to read it from a message of its topic.
pub struct Signal {
    pub name: &'static str,
    pub unit: &'static str,
    pub topic: Topic,
    pub read: fn(&Sent) -> Option<f64>,
}

/// What is drawn of each role: its main outputs.
fn signals(id: ProcessId) -> Vec<Signal> {
    macro_rules! sig {
        ($name:expr, $unit:expr, $topic:expr, $variant:ident, $m:ident => $e:expr) => {
            Signal {
                name: $name,
                unit: $unit,
                topic: $topic,
                read: |s| match s {
                    Sent::$variant($m) => Some($e),
                    _ => None,
                },
            }
        };
    }
    match id {
        ProcessId::Agent(i) => vec![
            sig!("thrust U_s", "m/s^2", Topic::Command(i), Command, m => m.thrust),
            sig!("U_p", "rad/s^2", Topic::Command(i), Command, m => m.torque[0]),
            sig!("U_q", "rad/s^2", Topic::Command(i), Command, m => m.torque[1]),
            sig!("U_r", "rad/s^2", Topic::Command(i), Command, m => m.torque[2]),
            sig!("chi x", "m", Topic::Telemetry(i), Telemetry, m => m.chi[0]),
            sig!("chi y", "m", Topic::Telemetry(i), Telemetry, m => m.chi[1]),
            sig!("chi z", "m", Topic::Telemetry(i), Telemetry, m => m.chi[2]),
        ],
        ProcessId::Plant(i) => vec![
            sig!("x", "m", Topic::State(i), State, m => m.position[0]),
            sig!("y", "m", Topic::State(i), State, m => m.position[1]),
            sig!("z", "m", Topic::State(i), State, m => m.position[2]),
            sig!("psi", "rad", Topic::State(i), State, m => m.attitude[2]),
        ],
        ProcessId::Leader => vec![
            sig!("n x", "m", Topic::Reference, Reference, m => m.n[0]),
            sig!("n y", "m", Topic::Reference, Reference, m => m.n[1]),
            sig!("n z", "m", Topic::Reference, Reference, m => m.n[2]),
            sig!("psi_0", "rad", Topic::Reference, Reference, m => m.psi0),
        ],
    }
}

/// The series of a what-if: per tick, each signal replayed and recorded.
pub struct Series {
    pub signals: Vec<Signal>,
    pub t: Vec<f64>,
    /// Per signal.
    pub replayed: Vec<Vec<f64>>,
    pub recorded: Vec<Vec<f64>>,
    dt: f64,
}

impl Series {
    /// The panels of the what-if figure, one per signal.
    fn lines(&self) -> Vec<WhatIfSignal<'_>> {
        self.signals
            .iter()
            .zip(self.replayed.iter().zip(&self.recorded))
            .map(|(sig, (replayed, recorded))| WhatIfSignal {
                name: sig.name,
                unit: sig.unit,
                replayed,
                recorded,
            })
            .collect()
    }
}

impl Observer for Series {
    fn tick(&mut self, k: u64, outputs: &[Topic], sent: &[Sent], recorded: &TickMessages) {
        self.t.push(k as f64 * self.dt);
        for (j, s) in self.signals.iter().enumerate() {
            let mine = outputs
                .iter()
                .zip(sent)
                .find(|(t, _)| **t == s.topic)
                .and_then(|(_, m)| (s.read)(m));
            let theirs = recorded.get(s.topic).and_then(|m| (s.read)(&m));
            self.replayed[j].push(mine.unwrap_or(f64::NAN));
            self.recorded[j].push(theirs.unwrap_or(f64::NAN));
        }
    }
}

/// The what-if of each role in `ids`.
pub fn run(recording: &Recording, ids: &[ProcessId], args: &ReplayArgs) -> Result<ExitCode> {
    let text =
        quadswarm::config::overrides::apply(&recording.scenario_text, &recording.path, &args.set)?;
    let scenario = Scenario::from_toml(&text, &recording.path)?;
    if scenario.uavs() != recording.scenario.uavs() || scenario.graph != recording.scenario.graph {
        bail!(
            "--set {}: a what-if keeps the recorded swarm and graph (its inputs are the run's)",
            args.set.join(" --set ")
        );
    }
    if args.from_tick > 0 {
        bail!(
            "--set replays from tick 0: a keyframe holds the recorded settings, not the changed ones"
        );
    }
    let changes = args.set.join(", ");
    for &id in ids {
        let signals = signals(id);
        let n = signals.len();
        let mut series = Series {
            signals,
            t: Vec::new(),
            replayed: vec![Vec::new(); n],
            recorded: vec![Vec::new(); n],
            dt: scenario.dt(),
        };
        let o = replay_role(
            recording,
            &scenario,
            id,
            0,
            args.to_tick,
            false,
            &mut series,
        )?;
        let dir = args.out.clone().unwrap_or_else(|| {
            let run = if recording.path.is_file() {
                recording
                    .path
                    .parent()
                    .map(Path::to_path_buf)
                    .unwrap_or_default()
            } else {
                recording.path.clone()
            };
            run.join(format!("whatif-{id}"))
        });
        crate::output::create_out_dir(&dir)?;
        let csv = write_csv(&dir, &series)?;
        let title = format!("What-if, open loop: {id} with {changes}, fed the recorded inputs");
        let figures = crate::plot::whatif::draw_whatif(&dir, &title, &series.t, &series.lines())?;
        println!(
            "{id}: open loop with {changes}, ticks 0 to {}: {} and {} (recorded inputs: the rest \
             of the swarm did not react to the change)",
            o.last.map_or_else(|| "-".into(), |k| k.to_string()),
            csv.display(),
            figures
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        if let Some((k, field)) = &o.non_finite {
            println!("  first value not finite: {field} at tick {k}");
        }
    }
    Ok(crate::exit::code(crate::exit::OK))
}

fn write_csv(dir: &Path, s: &Series) -> Result<PathBuf> {
    let path = dir.join("whatif.csv");
    let file = std::fs::File::create(&path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let mut header = vec!["t".to_string()];
    for sig in &s.signals {
        let name = sig.name.replace(' ', "_");
        header.push(format!("{name}_whatif"));
        header.push(format!("{name}_recorded"));
    }
    let write = |w: &mut std::io::BufWriter<std::fs::File>| -> std::io::Result<()> {
        writeln!(w, "{}", header.join(","))?;
        for (r, t) in s.t.iter().enumerate() {
            write!(w, "{t}")?;
            for j in 0..s.signals.len() {
                write!(w, ",{},{}", s.replayed[j][r], s.recorded[j][r])?;
            }
            writeln!(w)?;
        }
        w.flush()
    };
    write(&mut w).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}
