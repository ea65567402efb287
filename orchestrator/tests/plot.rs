//! `plot::plot_run` on small hand-written output folders.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use quadswarm_orchestrator::plot::{FIGURES, plot_run};

/// The per-UAV columns of `timeseries.csv`, written out here rather than taken from
/// `quadswarm_orchestrator::columns`: the synthetic runs are then files in the documented format,
/// so a renamed, dropped or reordered column in the table (which old run folders and outside
/// scripts would no longer match) fails these tests instead of passing on both sides.
const PER_UAV: [&str; 24] = [
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "phi",
    "theta",
    "psi",
    "ex",
    "ey",
    "ez",
    "e",
    "eps_phi",
    "eps_theta",
    "eps_psi",
    "Us",
    "Up",
    "Uq",
    "Ur",
    "W1",
    "W2",
    "W3",
    "W4",
];

/// The swarm's columns, after every UAV's: the closest pair of collision envelopes.
const SWARM: [&str; 3] = ["closest_separation", "closest_a", "closest_b"];

/// A fresh, empty folder under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let dir = std::env::temp_dir().join(format!(
            "quadswarm-plot-test-{tag}-{}-{nanos}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn header(uavs: usize) -> String {
    let mut cols = vec!["t".to_owned(), "nx".into(), "ny".into(), "nz".into()];
    for i in 1..=uavs {
        cols.extend(PER_UAV.iter().map(|q| format!("{q}_{i}")));
    }
    cols.extend(SWARM.map(String::from));
    cols.join(",")
}

/// One CSV row of two UAVs at time `t`: the leader on n(t) = (0.1 t, 0.001 t^2, 0.1 t), UAV i
/// at n + F_i + err with F_i = (cos(pi i), sin(pi i), 0) and err = (exp(-t), 0, 0); their
/// envelopes 2.5 apart (normalised), but 0.9 (overlapping) at t = 2 s.
fn row(t: f64) -> Vec<f64> {
    let n = [0.1 * t, 0.001 * t * t, 0.1 * t];
    let mut v = vec![t, n[0], n[1], n[2]];
    for i in 1..=2 {
        let a = std::f64::consts::PI * i as f64;
        let err = (-t).exp();
        let h = [n[0] + a.cos() + err, n[1] + a.sin(), n[2]];
        let w = 650.0 + 10.0 * (t + i as f64).sin();
        v.extend([
            h[0],
            h[1],
            h[2],
            0.1,
            0.002 * t,
            0.1,
            0.05 * (t * 2.0).sin(),
            -0.04 * (t * 3.0).cos(),
            t,
            err,
            0.0,
            0.0,
            err,
            0.1 * err,
            -0.2 * err,
            0.01 * t.sin(),
            9.8 + err,
            (5.0 * t).sin(),
            (4.0 * t).cos(),
            0.1 * t.sin(),
            w,
            w + 5.0,
            w - 5.0,
            w + 1.0,
        ]);
    }
    v.extend([2.5 - 1.6 * (-(t - 2.0) * (t - 2.0)).exp(), 1.0, 2.0]);
    v
}

fn write_run(dir: &Path, rows: &[Vec<f64>]) {
    let mut csv = header(2);
    csv.push('\n');
    for r in rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
        writeln!(csv, "{}", cells.join(",")).unwrap();
    }
    std::fs::write(dir.join("timeseries.csv"), csv).unwrap();
    std::fs::write(dir.join("summary.json"), r#"{"scenario":"synthetic"}"#).unwrap();
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.len() > 33, "PNG too short");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR", "first chunk is IHDR");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

fn check_figures(dir: &Path, written: &[PathBuf], scenario: &str) {
    let plots = dir.join("plots");
    assert_eq!(written.len(), 2 * FIGURES.len(), "{written:?}");
    for name in FIGURES {
        let png = plots.join(format!("{name}.png"));
        let svg = plots.join(format!("{name}.svg"));
        assert!(written.contains(&png) && written.contains(&svg), "{name}");

        let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        let (w, h) = png_size(&bytes);
        assert!(w >= 400 && h >= 400, "{name}.png is {w}x{h}");
        let img = image::load_from_memory(&bytes)
            .unwrap_or_else(|e| panic!("{name}.png does not decode: {e}"))
            .to_rgb8();
        assert_eq!(img.dimensions(), (w, h));
        let mut colours = std::collections::HashSet::new();
        let mut not_white = 0usize;
        for p in img.pixels() {
            colours.insert(p.0);
            if p.0 != [255, 255, 255] {
                not_white += 1;
            }
        }
        assert!(
            colours.len() > 20,
            "{name}.png has {} colours",
            colours.len()
        );
        let share = not_white as f64 / f64::from(w * h);
        assert!(share > 0.01, "{name}.png is {share} non-white");

        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("<svg"), "{name}.svg");
        assert!(
            text.contains(scenario),
            "{name}.svg lacks the scenario name"
        );
    }
}

#[test]
fn writes_every_figure_for_a_small_run() {
    let tmp = TempDir::new("small");
    let rows: Vec<Vec<f64>> = (0..50).map(|k| row(f64::from(k) * 0.1)).collect();
    write_run(&tmp.0, &rows);
    let written = plot_run(&tmp.0).expect("plot_run");
    check_figures(&tmp.0, &written, "synthetic");
    // Twice is fine: the files are overwritten.
    plot_run(&tmp.0).expect("second plot_run");
}

#[test]
fn a_single_row_and_missing_values_do_not_panic() {
    let tmp = TempDir::new("one-row");
    write_run(&tmp.0, &[row(0.0)]);
    let written = plot_run(&tmp.0).expect("plot_run with one row");
    check_figures(&tmp.0, &written, "synthetic");

    // NaN and infinities (a run that blew up), a constant series and a zero error on the log axis.
    let tmp = TempDir::new("nan");
    let mut rows: Vec<Vec<f64>> = (0..40).map(|k| row(f64::from(k) * 0.1)).collect();
    for (k, r) in rows.iter_mut().enumerate() {
        if k >= 30 {
            r[4] = f64::NAN; // x_1
            r[4 + 12] = f64::INFINITY; // e_1
            r[4 + 17] = f64::NEG_INFINITY; // Up_1
        }
        r[4 + 24 + 12] = if k == 5 { 0.0 } else { r[4 + 24 + 12] }; // e_2
        r[4 + 24 + 16] = 9.8; // Us_2 constant
    }
    write_run(&tmp.0, &rows);
    let written = plot_run(&tmp.0).expect("plot_run with NaN and inf");
    check_figures(&tmp.0, &written, "synthetic");

    // Every value missing.
    let tmp = TempDir::new("all-nan");
    let rows: Vec<Vec<f64>> = (0..5)
        .map(|k| {
            let mut r = row(f64::from(k));
            r[1..].iter_mut().for_each(|v| *v = f64::NAN);
            r
        })
        .collect();
    write_run(&tmp.0, &rows);
    plot_run(&tmp.0).expect("plot_run with every value NaN");
}

#[test]
fn the_scenario_name_falls_back_to_the_folder() {
    let tmp = TempDir::new("no-summary");
    write_run(&tmp.0, &[row(0.0), row(0.1)]);
    std::fs::remove_file(tmp.0.join("summary.json")).unwrap();
    let written = plot_run(&tmp.0).expect("plot_run without summary.json");
    let folder = tmp.0.file_name().unwrap().to_string_lossy().into_owned();
    check_figures(&tmp.0, &written, &folder);
}

/// The column table is the format this file writes: a change to it is a change of the file
/// format, to be made here (and in the README) on purpose.
#[test]
fn the_column_table_is_the_documented_format() {
    assert_eq!(
        quadswarm_orchestrator::columns::header(2).join(","),
        header(2)
    );
}

/// `closest_approach` draws the closest separation against the touching line, with the least
/// of every tick from `summary.json`; a CSV without its column (written before it) or whose
/// separation is never finite (one UAV) leaves the figure out and draws the rest.
#[test]
fn the_closest_approach_is_drawn_only_where_there_is_one() {
    let tmp = TempDir::new("closest");
    let rows: Vec<Vec<f64>> = (0..50).map(|k| row(f64::from(k) * 0.1)).collect();
    write_run(&tmp.0, &rows);
    std::fs::write(
        tmp.0.join("summary.json"),
        r#"{"scenario":"synthetic","safety":{"min_separation":0.8875,
            "min_separation_pair":[1,2],"min_separation_t":1.995}}"#,
    )
    .unwrap();
    let written = plot_run(&tmp.0).expect("plot_run");
    check_figures(&tmp.0, &written, "synthetic");
    let svg = std::fs::read_to_string(tmp.0.join("plots/closest_approach.svg")).unwrap();
    for text in [
        "closest approach of two collision envelopes",
        "envelopes touch",
        "least of all ticks: 0.8875 (UAVs 1, 2; 1.995 s)",
    ] {
        assert!(svg.contains(text), "closest_approach.svg lacks {text:?}");
    }
    // The axis reaches past 2.5, the largest value (under 4 x the touching line): not cut.
    assert!(!svg.contains("axis cut"), "closest_approach.svg is cut");

    let others = |written: &[PathBuf]| {
        let names: Vec<String> = written
            .iter()
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        for name in FIGURES {
            let want = usize::from(name != "closest_approach") * 2;
            let got = names.iter().filter(|n| *n == name).count();
            assert_eq!(got, want, "{name}: {names:?}");
        }
    };
    // An older file: the same rows without the swarm's columns.
    let old = TempDir::new("closest-old");
    let csv = std::fs::read_to_string(tmp.0.join("timeseries.csv")).unwrap();
    let cut: Vec<String> = csv
        .lines()
        .map(|l| l.rsplitn(SWARM.len() + 1, ',').last().unwrap().to_owned())
        .collect();
    assert!(cut[0].ends_with("W4_2"), "{}", cut[0]);
    std::fs::write(old.0.join("timeseries.csv"), cut.join("\n") + "\n").unwrap();
    others(&plot_run(&old.0).expect("plot_run of an older file"));
    // No pair: the separation is infinite throughout.
    let alone = TempDir::new("closest-alone");
    let rows: Vec<Vec<f64>> = rows
        .into_iter()
        .map(|mut r| {
            let n = r.len();
            r[n - 3..].copy_from_slice(&[f64::INFINITY, 0.0, 0.0]);
            r
        })
        .collect();
    write_run(&alone.0, &rows);
    assert!(
        std::fs::read_to_string(alone.0.join("timeseries.csv"))
            .unwrap()
            .contains(",inf,0,0\n")
    );
    others(&plot_run(&alone.0).expect("plot_run without a pair"));
}

fn error_of(dir: &Path) -> String {
    format!("{:#}", plot_run(dir).expect_err("plot_run should fail"))
}

#[test]
fn missing_or_malformed_inputs_give_errors_naming_the_file() {
    let tmp = TempDir::new("errors");
    let missing = tmp.0.join("no-such-run");
    let e = error_of(&missing);
    assert!(e.contains("no-such-run"), "{e}");

    // No CSV.
    let e = error_of(&tmp.0);
    assert!(e.contains("timeseries.csv"), "{e}");

    // Empty CSV.
    std::fs::write(tmp.0.join("timeseries.csv"), "").unwrap();
    let e = error_of(&tmp.0);
    assert!(e.contains("timeseries.csv") && e.contains("empty"), "{e}");

    // Header only.
    std::fs::write(tmp.0.join("timeseries.csv"), header(2) + "\n").unwrap();
    let e = error_of(&tmp.0);
    assert!(e.contains("timeseries.csv") && e.contains("no data"), "{e}");

    // A column missing.
    let bad = header(2).replace(",W4_2", "");
    std::fs::write(tmp.0.join("timeseries.csv"), bad + "\n").unwrap();
    let e = error_of(&tmp.0);
    assert!(e.contains("timeseries.csv") && e.contains("W4_2"), "{e}");

    // No UAV at all.
    std::fs::write(tmp.0.join("timeseries.csv"), "t,nx,ny,nz\n0,0,0,0\n").unwrap();
    let e = error_of(&tmp.0);
    assert!(e.contains("x_1"), "{e}");

    // A cell that is not a number, on the third line.
    write_run(&tmp.0, &[row(0.0), row(0.1)]);
    let csv = std::fs::read_to_string(tmp.0.join("timeseries.csv")).unwrap();
    let mut lines: Vec<String> = csv.lines().map(str::to_owned).collect();
    lines[2] = lines[2].replacen("0.1", "zero point one", 1);
    std::fs::write(tmp.0.join("timeseries.csv"), lines.join("\n")).unwrap();
    let e = error_of(&tmp.0);
    assert!(
        e.contains("timeseries.csv") && e.contains("line 3") && e.contains("zero point one"),
        "{e}"
    );

    // A short row.
    write_run(&tmp.0, &[row(0.0), row(0.1)]);
    let mut csv = std::fs::read_to_string(tmp.0.join("timeseries.csv")).unwrap();
    csv.push_str("0.2,1,2\n");
    std::fs::write(tmp.0.join("timeseries.csv"), csv).unwrap();
    let e = error_of(&tmp.0);
    assert!(e.contains("timeseries.csv"), "{e}");

    // A summary that is not JSON.
    write_run(&tmp.0, &[row(0.0), row(0.1)]);
    std::fs::write(tmp.0.join("summary.json"), "{not json").unwrap();
    let e = error_of(&tmp.0);
    assert!(e.contains("summary.json"), "{e}");
}
