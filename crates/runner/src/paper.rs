//! `tddob paper`: the paper's Section 3 study, every plant under every member of the DOB family.

use std::path::{Path, PathBuf};

use crate::error::{Argument, Error, Kind};
use crate::recording::Viewer;
use crate::{run_scene, RunOptions};

/// One row of the study: a variant of the unified DOB as the paper draws it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PaperVariant {
    /// Label in the table and name of the output folder.
    pub label: &'static str,
    /// Where the paper shows it.
    pub figure: &'static str,
    /// `controller.variant` in the scene.
    pub variant: &'static str,
    /// With the study's low-pass Q filter instead of `Q = 1`.
    pub low_pass: bool,
}

pub const VARIANTS: [PaperVariant; 8] = [
    PaperVariant {
        label: "pd",
        figure: "PD alone",
        variant: "pd",
        low_pass: false,
    },
    PaperVariant {
        label: "inverse-model",
        figure: "Fig. 1",
        variant: "inverse-model",
        low_pass: false,
    },
    PaperVariant {
        label: "inverse-model+Q",
        figure: "Fig. 2",
        variant: "inverse-model",
        low_pass: true,
    },
    PaperVariant {
        label: "td-ideal",
        figure: "Fig. 3",
        variant: "td-ideal",
        low_pass: false,
    },
    PaperVariant {
        label: "td-delayed",
        figure: "Fig. 4",
        variant: "td-delayed",
        low_pass: false,
    },
    PaperVariant {
        label: "td-delayed+Q",
        figure: "Fig. 4 + Q",
        variant: "td-delayed",
        low_pass: true,
    },
    PaperVariant {
        label: "td-direct",
        figure: "Fig. 7",
        variant: "td-direct",
        low_pass: false,
    },
    PaperVariant {
        label: "td-high-gain",
        figure: "eq. 15",
        variant: "td-high-gain",
        low_pass: false,
    },
];

/// Metric windows the paper scenes must declare: DOB off (3–5 s) and DOB on (7–10 s).
/// Where the paper figure starts, s: after the initial step has settled, before the DOB is on.
pub const PAPER_FROM: f64 = 2.0;

pub const WINDOW_OFF: &str = "dob_off";
pub const WINDOW_ON: &str = "dob_on";

/// One line of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperRow {
    pub plant: String,
    pub variant: PaperVariant,
    /// max |e| with the DOB off and on, over the two windows, m.
    pub max_error_off: f64,
    pub max_error_on: f64,
    pub diverged: bool,
}

impl PaperRow {
    /// How many times smaller the error is with the DOB on.
    pub fn ratio(&self) -> f64 {
        self.max_error_off / self.max_error_on
    }
}

/// Options of the study.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperOptions {
    /// Folder of the plant scenes (`*.toml`, run in file-name order).
    pub scenes: PathBuf,
    pub out: PathBuf,
    /// ω of the second-order binomial Q used by the `+Q` rows, rad/s.
    pub q_bandwidth: f64,
    pub recording: bool,
    /// Stops the runs at their next sample.
    pub stop: crate::StopToken,
}

fn scene_files(dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| Error::input_io(dir, "cannot list scenes", e))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::bad_input(dir, "no *.toml scenes in this folder"));
    }
    Ok(files)
}

/// Runs every plant scene under every variant. The study's folder is staged as a run's is:
/// it replaces `options.out` whole at the end (only a folder tddob wrote), and a failed start
/// leaves it as it was. Ctrl-C (or SIGTERM) stops at the next sample: what ran is written,
/// and the interrupt is returned.
pub fn run(options: &PaperOptions) -> Result<Vec<PaperRow>, Error> {
    if !(options.q_bandwidth.is_finite() && options.q_bandwidth > 0.0) {
        return Err(Error::argument(
            Argument::QBandwidth,
            None,
            format!("must be finite and > 0, got {}", options.q_bandwidth),
        ));
    }
    let files = scene_files(&options.scenes)?;
    // Every scene is checked before anything is written, and must reach past the start of
    // the figure's window.
    for file in &files {
        let loaded = crate::scene::load(file, &[])?;
        if loaded.scene.duration <= PAPER_FROM {
            return Err(loaded
                .error(
                    "duration",
                    Kind::Inconsistent,
                    format!(
                    "{} s ends before {} s, where the paper figure starts (after the initial step has settled)",
                        loaded.scene.duration,
                        PAPER_FROM
                    ),
                )
                .into());
        }
    }
    let staged = crate::output::Staged::new(&options.out)?;
    match run_staged(options, &files, staged.path()) {
        Ok(rows) => {
            staged.commit()?;
            Ok(rows)
        }
        Err(e @ Error::Interrupted { .. }) => {
            staged.commit()?;
            Err(e)
        }
        Err(e) => Err(staged.unstage(e)),
    }
}

fn run_staged(
    options: &PaperOptions,
    files: &[PathBuf],
    out: &Path,
) -> Result<Vec<PaperRow>, Error> {
    let mut rows = Vec::new();
    for file in files {
        let plant = file
            .file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        for variant in VARIANTS {
            let q_filter = if variant.low_pass {
                format!(
                    "{{type=\"low-pass\", order=2, bandwidth={:?}}}",
                    options.q_bandwidth
                )
            } else {
                "{type=\"identity\"}".to_string()
            };
            let run = RunOptions {
                overrides: vec![
                    format!("controller.variant={}", variant.variant),
                    format!("controller.q_filter={q_filter}"),
                ],
                out: out.join(&plant).join(variant.label),
                recording: options.recording,
                viewer: Viewer::None,
                stop: options.stop.clone(),
            };
            let metrics = match run_scene(file, &run) {
                Ok(report) => report.metrics,
                Err(Error::Diverged { .. }) => {
                    rows.push(PaperRow {
                        plant: plant.clone(),
                        variant,
                        max_error_off: f64::NAN,
                        max_error_on: f64::NAN,
                        diverged: true,
                    });
                    continue;
                }
                Err(e) => return Err(e),
            };
            let joint = metrics
                .joints
                .values()
                .next()
                .ok_or_else(|| Error::bad_input(file, "plant has no joint"))?;
            let window = |name: &str| {
                joint
                    .windows
                    .get(name)
                    .and_then(|w| w.max_abs_error)
                    .ok_or_else(|| {
                        Error::from(tddob_lab::Error::scene(
                            file,
                            format!("metrics.windows.{name}"),
                            Kind::Missing,
                            "the paper study needs this window",
                        ))
                    })
            };
            rows.push(PaperRow {
                plant: plant.clone(),
                variant,
                max_error_off: window(WINDOW_OFF)?,
                max_error_on: window(WINDOW_ON)?,
                diverged: false,
            });
        }
    }
    Ok(rows)
}

/// The study as a Markdown table.
pub fn table(rows: &[PaperRow]) -> String {
    let mut out = String::from(
        "| plant | variant | paper | max\\|e\\| DOB off (3–5 s) | max\\|e\\| DOB on (7–10 s) | ratio |\n|---|---|---|---:|---:|---:|\n",
    );
    for r in rows {
        if r.diverged {
            out.push_str(&format!(
                "| {} | {} | {} | diverged | diverged | – |\n",
                r.plant, r.variant.label, r.variant.figure
            ));
        } else {
            out.push_str(&format!(
                "| {} | {} | {} | {:.3e} | {:.3e} | {:.0} |\n",
                r.plant,
                r.variant.label,
                r.variant.figure,
                r.max_error_off,
                r.max_error_on,
                r.ratio()
            ));
        }
    }
    out
}
