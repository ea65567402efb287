//! The output folder of a run: which files it gets ([`Outputs`]), `timeseries.csv` and
//! `summary.json`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use quadswarm::Scenario;

use crate::columns;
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

/// One of the files a run may leave out (`--outputs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Output {
    /// `timeseries.csv`: every kept tick.
    Csv,
    /// `run.mcap`: every kept tick, for Foxglove.
    Mcap,
    /// `plots/`: the figures, from the run's rows reduced on the fly (no CSV needed).
    Plots,
    /// None of them: only `summary.json`, `scenario.toml` (and the process logs).
    None,
}

impl Output {
    /// Every file: the default of `--outputs`.
    pub const EVERY: [Output; 3] = [Output::Csv, Output::Mcap, Output::Plots];
}

/// Which of the optional files a run writes. `summary.json` and `scenario.toml` are always
/// written: they are the verdict and how to reproduce it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Outputs {
    pub csv: bool,
    pub mcap: bool,
    pub plots: bool,
}

impl Outputs {
    pub const ALL: Outputs = Outputs {
        csv: true,
        mcap: true,
        plots: true,
    };

    /// The files named in `--outputs`; `none` alone means none of them.
    pub fn from_list(list: &[Output]) -> Result<Self, String> {
        if list.contains(&Output::None) {
            if list.len() > 1 {
                return Err("--outputs none cannot be combined with other outputs".into());
            }
            return Ok(Self {
                csv: false,
                mcap: false,
                plots: false,
            });
        }
        Ok(Self {
            csv: list.contains(&Output::Csv),
            mcap: list.contains(&Output::Mcap),
            plots: list.contains(&Output::Plots),
        })
    }
}

/// Writes `timeseries.csv` row by row (every `every`-th tick), if asked to, and `summary.json`
/// at the end. Memory does not grow with the run: rows go straight to a buffered file.
pub struct RunRecorder {
    dir: PathBuf,
    csv: Option<CsvRows>,
    every: u64,
    run: RunFacts,
}

/// `timeseries.csv` being written.
struct CsvRows {
    writer: csv::Writer<BufWriter<File>>,
    values: Vec<f64>,
    text: Vec<String>,
}

pub use crate::summary_file::RunFacts;

impl RunRecorder {
    /// Records `timeseries.csv` and `summary.json` into `dir` (created if missing).
    pub fn create(dir: &Path, scenario: &Scenario) -> Result<Self> {
        Self::with_csv(dir, scenario, true)
    }

    /// Records `summary.json`, and `timeseries.csv` if `csv`, into `dir`.
    pub fn with_csv(dir: &Path, scenario: &Scenario, csv: bool) -> Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
        let csv = if csv {
            let path = dir.join("timeseries.csv");
            let file =
                File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
            let mut writer = csv::Writer::from_writer(BufWriter::new(file));
            let header = columns::header(scenario.uavs());
            writer.write_record(&header)?;
            Some(CsvRows {
                writer,
                values: Vec::with_capacity(header.len()),
                text: Vec::with_capacity(header.len()),
            })
        } else {
            None
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            csv,
            every: scenario.spec.output.every,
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
        let Some(csv) = &mut self.csv else {
            return Ok(());
        };
        if !frame.tick.is_multiple_of(self.every) {
            return Ok(());
        }
        columns::row(frame, monitor, &mut csv.values);
        csv.text.clear();
        csv.text.extend(csv.values.iter().map(f64::to_string));
        csv.writer.write_record(&csv.text)?;
        Ok(())
    }

    /// What summary.json says of the run itself (mode, wall time).
    pub fn set_run(&mut self, run: RunFacts) {
        self.run = run;
    }

    pub fn finish(mut self, summary: &Summary) -> Result<()> {
        if let Some(csv) = &mut self.csv {
            csv.writer.flush()?;
        }
        let path = self.dir.join("summary.json");
        let mut f =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        serde_json::to_writer_pretty(&mut f, &SummaryFile::new(summary, self.run))?;
        writeln!(f)?;
        Ok(())
    }
}
