//! The runner's errors, as data: the lab's (a scene, its files, its robot), a command's
//! [`Argument`], a file read or written (with the source error), the run's end (diverged,
//! interrupted). Nothing here is worded for one front end: an argument is named by the
//! front end's [`Names`] when the error is rendered ([`Error::render`]); `Display` is the
//! CLI's rendering (its flags, in the `cli` module).

use std::path::PathBuf;

pub use tddob_lab::error::{Kind, Location, Origin, ReadError, Subject};

/// The error a library below reported, kept as the source of one of tddob's (Rerun's,
/// plotters', serde's).
pub type Cause = Box<dyn std::error::Error + Send + Sync>;

/// An argument of a command, as the front ends take it: the CLI as a flag (`--lock`), Python
/// as a keyword argument (`lock=`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Argument {
    /// A scene override, `key=value`.
    Set,
    /// A sweep's axis, `key=v1,v2,...`.
    Grid,
    /// A sweep's slice, `i/n`.
    Shard,
    /// Runs at once.
    Jobs,
    /// `compare`'s controller variants.
    Controllers,
    /// `analyze`'s configurations.
    Samples,
    /// `inspect`'s held joints, `JOINT=VALUE`.
    Lock,
    /// `inspect`'s configuration.
    Q,
    /// `inspect`'s velocities.
    Qd,
    InertiaFloor,
    InertiaRepair,
    /// An output folder or file.
    Out,
    /// `check`'s scenes, `paper`'s scene folder.
    Scenes,
    /// `check`'s rewrite of the baselines.
    Bless,
    /// `check`'s JUnit report.
    Junit,
    /// `paper`'s bandwidth of Q.
    QBandwidth,
    /// A viewer to stream to.
    Connect,
    /// `plot`'s joints.
    Joints,
    /// `plot`'s time window.
    Window,
    /// `plot`'s quantities of a sweep.
    X,
    Y,
    Along,
}

/// How a front end names its arguments.
pub trait Names {
    /// `argument` as its users write it: `--lock` (CLI), `lock` (Python).
    fn argument(&self, argument: Argument) -> &'static str;

    /// `argument` with the value given, `--lock ghost`.
    fn given(&self, argument: Argument, value: &str) -> String {
        format!("{} {value}", self.argument(argument))
    }

    /// The arguments that hold the joints `locks` (joint, position) there: `` `--lock J=V` ``.
    fn locks(&self, locks: &[(String, f64)]) -> String {
        let each: Vec<String> = locks
            .iter()
            .map(|(j, v)| format!("{} {j}={v}", self.argument(Argument::Lock)))
            .collect();
        format!("`{}`", each.join(" "))
    }
}

/// A sentence that may name arguments (`... choose another --out`): each front end names
/// them its own way.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Text(Vec<Part>);

#[derive(Clone, Debug, PartialEq, Eq)]
enum Part {
    Words(String),
    Argument(Argument),
}

impl Text {
    /// This sentence followed by the name of `argument`.
    pub fn and(mut self, argument: Argument) -> Self {
        self.0.push(Part::Argument(argument));
        self
    }

    /// This sentence followed by `more`.
    pub fn then_text(mut self, more: Text) -> Self {
        self.0.extend(more.0);
        self
    }

    /// This sentence followed by `words`.
    pub fn then(mut self, words: impl Into<String>) -> Self {
        self.0.push(Part::Words(words.into()));
        self
    }

    fn map_words(self, text: &dyn Fn(String) -> String) -> Self {
        Text(
            self.0
                .into_iter()
                .map(|p| match p {
                    Part::Words(w) => Part::Words(text(w)),
                    a => a,
                })
                .collect(),
        )
    }

    /// The sentence with its arguments named by `names`.
    pub fn render(&self, names: &dyn Names) -> String {
        self.0
            .iter()
            .map(|p| match p {
                Part::Words(w) => w.as_str(),
                Part::Argument(a) => names.argument(*a),
            })
            .collect()
    }
}

impl From<String> for Text {
    fn from(words: String) -> Self {
        Text(vec![Part::Words(words)])
    }
}

impl From<&str> for Text {
    fn from(words: &str) -> Self {
        Text::from(words.to_string())
    }
}

/// What is wrong with a file or folder.
#[derive(Debug)]
pub enum Problem {
    /// An operation on it failed: what tddob was doing (`cannot write`), and why.
    Io {
        doing: Option<&'static str>,
        source: std::io::Error,
    },
    /// It was not read: what it was read as (`cannot read baseline`), and why.
    Read {
        doing: Option<&'static str>,
        source: ReadError,
    },
    /// What tddob did with it (`not a sweep summary`, `cannot draw figure`) failed: the
    /// error of the library below.
    Failed { doing: &'static str, source: Cause },
    /// tddob will not use it, or will not replace it, and why.
    Refused(Text),
    /// `problem` arose while tddob wrote a new output for it, which is `kept` beside it.
    Changed {
        problem: Box<Problem>,
        kept: PathBuf,
    },
}

impl Problem {
    fn render(&self, names: &dyn Names) -> String {
        match self {
            Problem::Io {
                doing: Some(doing),
                source,
            } => format!("{doing}: {source}"),
            Problem::Io {
                doing: None,
                source,
            } => source.to_string(),
            Problem::Read {
                doing: Some(doing),
                source,
            } => format!("{doing}: {source}"),
            Problem::Read {
                doing: None,
                source,
            } => source.to_string(),
            Problem::Failed { doing, source } => format!("{doing}: {source}"),
            Problem::Refused(why) => why.render(names),
            Problem::Changed { problem, kept } => format!(
                "{} (it changed during the run); the new output is kept in {}",
                problem.render(names),
                kept.display()
            ),
        }
    }

    fn map_words(self, text: &dyn Fn(String) -> String) -> Self {
        match self {
            Problem::Refused(why) => Problem::Refused(why.map_words(text)),
            other => other,
        }
    }

    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Problem::Io { source, .. } => Some(source),
            Problem::Read { source, .. } => Some(source),
            Problem::Failed { source, .. } => Some(source.as_ref()),
            Problem::Refused(_) => None,
            Problem::Changed { problem, .. } => problem.source(),
        }
    }
}

/// Everything that stops a command.
#[derive(Debug)]
pub enum Error {
    /// A scene, a file it names or the robot it loads.
    Lab(tddob_lab::Error),
    /// A grid point of a sweep that the lab refuses. Its scene had the sweep's `fixed`
    /// overrides first, then one per axis: `point`.
    GridPoint {
        point: Vec<(String, String)>,
        fixed: usize,
        error: tddob_lab::Error,
    },
    /// A command's arguments are wrong together (no scenes to check, shards missing).
    Usage(Text),
    /// An argument of a command is wrong: its value as given, and what is wrong.
    Argument {
        argument: Argument,
        value: Option<String>,
        problem: Text,
    },
    /// A file or folder tddob reads (a scene folder, a URDF, a baseline, a summary, a run).
    Input { path: PathBuf, problem: Problem },
    /// A file or folder tddob writes.
    Output { path: PathBuf, problem: Problem },
    /// The Rerun recording could not be created, written or flushed.
    Recording { path: PathBuf, source: Cause },
    /// The simulation left its bounds; outputs up to `time` were written.
    Diverged {
        scene: PathBuf,
        time: f64,
        message: String,
    },
    /// Ctrl-C (or SIGTERM) stopped the run; outputs up to `time` were written.
    Interrupted { scene: PathBuf, time: f64 },
    /// Ctrl-C stopped a command before it wrote anything (the analysis).
    InterruptedEarly { scene: PathBuf },
    /// Ctrl-C stopped a sweep; its summary holds the runs that finished.
    InterruptedSweep {
        scene: PathBuf,
        finished: usize,
        runs: usize,
    },
}

/// The lab's words for an override, given by the front end's [`Names`]: `Set`, or `Grid` from
/// the `grid_from`th override on (a sweep's grid values follow its fixed overrides).
struct Overrides<'a> {
    names: &'a dyn Names,
    grid_from: usize,
}

impl tddob_lab::error::Vocabulary for Overrides<'_> {
    fn assignment(&self, index: usize, assignment: &str) -> String {
        let argument = if index >= self.grid_from {
            Argument::Grid
        } else {
            Argument::Set
        };
        self.names.given(argument, assignment)
    }

    fn locks(&self, locks: &[(String, f64)]) -> String {
        format!(
            "{} (scene: {})",
            self.names.locks(locks),
            tddob_lab::error::scene_locks(locks)
        )
    }
}

impl Error {
    /// An argument's error.
    pub fn argument(argument: Argument, value: Option<String>, problem: impl Into<Text>) -> Self {
        Error::Argument {
            argument,
            value,
            problem: problem.into(),
        }
    }

    /// A usage error: the command's arguments are wrong together.
    pub fn usage(text: impl Into<Text>) -> Self {
        Error::Usage(text.into())
    }

    /// An input's I/O error while `doing` something.
    pub fn input_io(path: impl Into<PathBuf>, doing: &'static str, source: std::io::Error) -> Self {
        Error::Input {
            path: path.into(),
            problem: Problem::Io {
                doing: Some(doing),
                source,
            },
        }
    }

    /// An input that was not read, `doing` what (`cannot read baseline`), or plainly.
    pub fn unread(
        path: impl Into<PathBuf>,
        doing: Option<&'static str>,
        source: ReadError,
    ) -> Self {
        Error::Input {
            path: path.into(),
            problem: Problem::Read { doing, source },
        }
    }

    /// An input that holds what tddob cannot use, or that it refuses.
    pub fn bad_input(path: impl Into<PathBuf>, why: impl Into<Text>) -> Self {
        Error::Input {
            path: path.into(),
            problem: Problem::Refused(why.into()),
        }
    }

    /// An input that is not `what` it should be (`not a sweep summary`): the parser's error.
    pub fn malformed(
        path: impl Into<PathBuf>,
        what: &'static str,
        source: impl Into<Cause>,
    ) -> Self {
        Error::Input {
            path: path.into(),
            problem: Problem::Failed {
                doing: what,
                source: source.into(),
            },
        }
    }

    /// An output's I/O error, `doing` something (or plainly).
    pub fn output_io(
        path: impl Into<PathBuf>,
        doing: Option<&'static str>,
        source: std::io::Error,
    ) -> Self {
        Error::Output {
            path: path.into(),
            problem: Problem::Io { doing, source },
        }
    }

    /// An output tddob will not write or replace, and why.
    pub fn refused(path: impl Into<PathBuf>, why: impl Into<Text>) -> Self {
        Error::Output {
            path: path.into(),
            problem: Problem::Refused(why.into()),
        }
    }

    /// This error with every path it names mapped by `path` and every sentence by `text`
    /// (a staging folder named as the folder it stands for).
    pub fn map_names(
        self,
        path: &dyn Fn(PathBuf) -> PathBuf,
        text: &dyn Fn(String) -> String,
    ) -> Self {
        let lab = |e: tddob_lab::Error| match e {
            tddob_lab::Error::Scene {
                location,
                kind,
                message,
            } => tddob_lab::Error::Scene {
                location,
                kind,
                message: text(message),
            },
            other => other,
        };
        match self {
            Error::Lab(e) => Error::Lab(lab(e)),
            Error::GridPoint {
                point,
                fixed,
                error,
            } => Error::GridPoint {
                point,
                fixed,
                error: lab(error),
            },
            Error::Input { path: p, problem } => Error::Input {
                path: path(p),
                problem: problem.map_words(text),
            },
            Error::Output { path: p, problem } => Error::Output {
                path: path(p),
                problem: problem.map_words(text),
            },
            Error::Recording { path: p, source } => Error::Recording {
                path: path(p),
                source: text(source.to_string()).into(),
            },
            Error::Diverged {
                scene,
                time,
                message,
            } => Error::Diverged {
                scene,
                time,
                message: text(message),
            },
            other => other,
        }
    }

    /// True for an error that an interrupt (Ctrl-C, SIGTERM) caused.
    pub fn is_interrupt(&self) -> bool {
        matches!(
            self,
            Error::Interrupted { .. }
                | Error::InterruptedEarly { .. }
                | Error::InterruptedSweep { .. }
        )
    }

    /// The error's one line, its arguments named by `names`.
    pub fn render(&self, names: &dyn Names) -> String {
        let overrides = |grid_from| Overrides { names, grid_from };
        match self {
            Error::Lab(e) => e.render(&overrides(usize::MAX)),
            Error::GridPoint {
                point,
                fixed,
                error,
            } => {
                let point: Vec<String> = point.iter().map(|(k, v)| format!("{k}={v}")).collect();
                format!(
                    "{} (in the grid point {})",
                    error.render(&overrides(*fixed)),
                    point.join(", ")
                )
            }
            Error::Argument {
                argument,
                value,
                problem,
            } => {
                let given = match value {
                    Some(v) => names.given(*argument, v),
                    None => names.argument(*argument).to_string(),
                };
                format!("{given}: {}", problem.render(names))
            }
            Error::Usage(text) => text.render(names),
            Error::Input { path, problem } | Error::Output { path, problem } => {
                format!("{}: {}", path.display(), problem.render(names))
            }
            Error::Recording { path, source } => {
                format!("recording {}: {source}", path.display())
            }
            Error::Diverged {
                scene,
                time,
                message,
            } => format!(
                "{}: simulation diverged at t = {time:.4} s: {message}",
                scene.display()
            ),
            Error::Interrupted { scene, time } => format!(
                "{}: interrupted at t = {time:.4} s; outputs up to then are written",
                scene.display()
            ),
            Error::InterruptedEarly { scene } => format!(
                "{}: interrupted before any output was written",
                scene.display()
            ),
            Error::InterruptedSweep {
                scene,
                finished,
                runs,
            } => format!(
                "{}: sweep interrupted; its summary holds the {finished} of {runs} runs that finished",
                scene.display()
            ),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            // Their lines are the lab's error's own.
            Error::Lab(e) | Error::GridPoint { error: e, .. } => std::error::Error::source(e),
            Error::Input { problem, .. } | Error::Output { problem, .. } => problem.source(),
            Error::Recording { source, .. } => Some(source.as_ref()),
            _ => None,
        }
    }
}

impl From<tddob_lab::Error> for Error {
    fn from(e: tddob_lab::Error) -> Self {
        Error::Lab(e)
    }
}

impl From<tddob_model::RobotError> for Error {
    fn from(e: tddob_model::RobotError) -> Self {
        Error::Lab(e.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// A front end of plain words.
    struct Words;

    impl Names for Words {
        fn argument(&self, argument: Argument) -> &'static str {
            match argument {
                Argument::Set => "set",
                Argument::Grid => "grid",
                Argument::Out => "out",
                _ => "other",
            }
        }
    }

    /// The lab's error for the `index`th of `overrides` (the first without `=`).
    fn bad_override(overrides: &[&str]) -> tddob_lab::Error {
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        tddob_lab::scene::parse(Path::new("s.toml"), "", &overrides).unwrap_err()
    }

    #[test]
    fn a_grid_value_is_named_as_the_grid_and_a_fixed_override_as_set() {
        let point = vec![("b".to_string(), "x".to_string())];
        let at = |fixed| Error::GridPoint {
            point: point.clone(),
            fixed,
            error: bad_override(&["a=1", "b"]),
        };
        assert_eq!(
            at(1).render(&Words),
            "s.toml: grid b: expected key=value (in the grid point b=x)"
        );
        assert_eq!(
            at(2).render(&Words),
            "s.toml: set b: expected key=value (in the grid point b=x)"
        );
        assert_eq!(
            Error::Lab(bad_override(&["b"])).to_string(),
            "s.toml: --set b: expected key=value"
        );
    }

    #[test]
    fn each_front_end_names_the_arguments_of_one_error() {
        let e = Error::argument(
            Argument::Out,
            Some("x".into()),
            Text::from("choose another ").and(Argument::Out),
        );
        assert_eq!(e.render(&Words), "out x: choose another out");
        assert_eq!(e.to_string(), "--out x: choose another --out");
    }

    #[test]
    fn a_staging_folder_is_named_as_the_folder_it_stands_for() {
        let staging = Path::new("/o/.tddob-1-0.tmp");
        let e = Error::refused(
            staging.join("trajectory.csv"),
            format!("{} is full", staging.display()),
        )
        .map_names(
            &|p: PathBuf| Path::new("/o/run").join(p.strip_prefix(staging).unwrap()),
            &|m: String| m.replace("/o/.tddob-1-0.tmp", "/o/run"),
        );
        assert_eq!(e.to_string(), "/o/run/trajectory.csv: /o/run is full");
    }

    #[test]
    fn an_io_error_is_kept_as_the_source() {
        let e = Error::output_io(
            "out",
            Some("cannot create output folder"),
            std::io::Error::from(std::io::ErrorKind::PermissionDenied),
        );
        let source = std::error::Error::source(&e).expect("a source");
        let io = source
            .downcast_ref::<std::io::Error>()
            .expect("an io::Error");
        assert_eq!(io.kind(), std::io::ErrorKind::PermissionDenied);
        assert!(e
            .to_string()
            .starts_with("out: cannot create output folder: "));
    }

    #[test]
    fn exit_codes_are_the_clis() {
        let diverged = Error::Diverged {
            scene: "s.toml".into(),
            time: 1.0,
            message: "joint `y`".into(),
        };
        assert_eq!(crate::cli::exit_code(&diverged), 3);
        let interrupted = Error::InterruptedEarly {
            scene: "s.toml".into(),
        };
        assert_eq!(crate::cli::exit_code(&interrupted), 130);
        assert_eq!(crate::cli::exit_code(&Error::Lab(bad_override(&["b"]))), 2);
    }
}
