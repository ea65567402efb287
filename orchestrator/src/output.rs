//! The output folder of a run: `timeseries.csv` and `summary.json`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use quadswarm::Scenario;

use crate::columns::{self, UavSample};
use crate::frame::SwarmFrame;
use crate::monitor::{Summary, SwarmMonitor};
use crate::summary_file::SummaryFile;

/// Picks a fresh folder `runs/<scenario>-<n>` when the user gave none.
pub fn default_out_dir(scenario: &str) -> PathBuf {
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let base = Path::new("runs");
    let mut k = 0;
    loop {
        let name = if k == 0 {
            format!("{scenario}-{stamp}")
        } else {
            format!("{scenario}-{stamp}-{k}")
        };
        let p = base.join(name);
        if !p.exists() {
            return p;
        }
        k += 1;
    }
}

/// Writes `timeseries.csv` row by row (every `every`-th tick) and `summary.json` at the end.
pub struct RunRecorder {
    dir: PathBuf,
    csv: csv::Writer<BufWriter<File>>,
    every: u64,
    uavs: usize,
    row: Vec<String>,
    run: RunFacts,
}

pub use crate::summary_file::RunFacts;

impl RunRecorder {
    pub fn create(dir: &Path, scenario: &Scenario) -> Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
        let path = dir.join("timeseries.csv");
        let file =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut csv = csv::Writer::from_writer(BufWriter::new(file));
        let header = columns::header(scenario.uavs());
        csv.write_record(&header)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            csv,
            every: scenario.spec.output.every,
            uavs: scenario.uavs(),
            row: Vec::with_capacity(header.len()),
            run: RunFacts {
                mode: "inproc",
                wall_time_s: 0.0,
            },
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Records the frame if it is one of the kept ticks. Numbers are written in Rust's
    /// shortest round-trip form, so equal runs give byte-identical files.
    pub fn record(&mut self, frame: &SwarmFrame, monitor: &SwarmMonitor) -> Result<()> {
        if !frame.tick.is_multiple_of(self.every) {
            return Ok(());
        }
        self.row.clear();
        self.row.push(frame.t.to_string());
        self.row
            .extend(frame.reference.n.iter().map(|x| x.to_string()));
        for i in 0..self.uavs {
            let sample = UavSample {
                state: &frame.states[i],
                error: monitor.error(frame, i),
                telemetry: &frame.telemetry[i],
                command: &frame.commands[i],
            };
            self.row.extend(
                columns::PER_UAV
                    .iter()
                    .map(|c| (c.value)(&sample).to_string()),
            );
        }
        self.csv.write_record(&self.row)?;
        Ok(())
    }

    /// What summary.json says of the run itself (mode, wall time).
    pub fn set_run(&mut self, run: RunFacts) {
        self.run = run;
    }

    pub fn finish(mut self, summary: &Summary) -> Result<()> {
        self.csv.flush()?;
        let path = self.dir.join("summary.json");
        let mut f =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        serde_json::to_writer_pretty(&mut f, &SummaryFile::new(summary, self.run))?;
        writeln!(f)?;
        Ok(())
    }
}
