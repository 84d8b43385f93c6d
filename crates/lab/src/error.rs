//! The lab's errors, as data: where a scene is wrong ([`Location`]: the file, the field, the
//! joint or link, and whether the text at fault came from an override), what kind of problem
//! it is ([`Kind`]), the sentence that says what is wrong, and the source error where there is
//! one. A front end words an override as its users give one ([`Vocabulary`]: the CLI's
//! `--set K=V`, Python's `set "K=V"`); `Display` uses the lab's plain words.

use std::path::PathBuf;

pub use tddob_model::{ReadError, RobotError};

/// Where in its input a scene is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// The scene file.
    pub file: PathBuf,
    /// The field's dotted path: `controller.q_filter.bandwidth`, `disturbance[0].joint`,
    /// `reference.panda_joint1.amplitude`; `(syntax)` for text that is no TOML, and the key of
    /// an override that names no place in the scene.
    pub field: String,
    /// The joint or link the problem concerns, when it concerns one.
    pub subject: Option<Subject>,
    /// Where the text at fault came from.
    pub origin: Origin,
}

/// A part of the plant a problem concerns.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Subject {
    Joint(String),
    Link(String),
}

/// Where the text at fault came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Origin {
    /// The scene (its file, with the overrides applied).
    File,
    /// An override given with the scene, the `index`th (0-based) of those passed to
    /// [`crate::scene::parse`], `key=value` as given: it is no assignment, or it names no
    /// place in the scene.
    Override { index: usize, assignment: String },
}

/// What kind of problem a scene has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Kind {
    /// The text is no TOML.
    Syntax,
    /// A key the scene format does not have.
    UnknownField,
    /// A value of the wrong type.
    WrongType,
    /// A value the scene needs is not given.
    Missing,
    /// NaN, or an infinity where a finite number is needed.
    NotFinite,
    /// A number outside its range.
    OutOfRange,
    /// A size or a cost past a bound tddob holds (entries, samples, steps, delays).
    TooLarge,
    /// A name (a variant, joint, link or window) the format, the plant or the scene lacks.
    UnknownName,
    /// A value that contradicts another value, or the plant.
    Inconsistent,
    /// An override that is no `key=value` or names no place in the scene.
    Override,
    /// A file the scene names that tddob does not read.
    File,
}

/// How a front end names what its users give it.
pub trait Vocabulary {
    /// The override `assignment` (`key=value`), the `index`th given with the scene.
    fn assignment(&self, index: usize, assignment: &str) -> String;

    /// How to hold the joints `locks` (joint, position: rad or m) at those positions; the
    /// scene's words by default.
    fn locks(&self, locks: &[(String, f64)]) -> String {
        scene_locks(locks)
    }
}

/// `plant.locked_joints = { J = V, ... }`: holding joints in a scene.
pub fn scene_locks(locks: &[(String, f64)]) -> String {
    let table: Vec<String> = locks.iter().map(|(j, v)| format!("{j} = {v:?}")).collect();
    format!("plant.locked_joints = {{ {} }}", table.join(", "))
}

/// The lab's own words: ``override `K=V` ``.
pub struct Plain;

impl Vocabulary for Plain {
    fn assignment(&self, _: usize, assignment: &str) -> String {
        format!("override `{assignment}`")
    }
}

/// Everything that stops a scene from being read, checked or built.
#[derive(Debug)]
pub enum Error {
    /// A scene (or an override) is malformed, out of range or inconsistent.
    Scene {
        /// Boxed: errors travel up every `Result` of the build.
        location: Box<Location>,
        kind: Kind,
        /// What is wrong, as a sentence without the location.
        message: String,
    },
    /// The scene file cannot be read.
    Read { file: PathBuf, source: ReadError },
    /// The URDF a scene names cannot be loaded; it names its file and element.
    Robot(RobotError),
}

impl Error {
    /// A problem of `field` of the scene `file`, in the file.
    pub fn scene(
        file: impl Into<PathBuf>,
        field: impl Into<String>,
        kind: Kind,
        message: impl Into<String>,
    ) -> Self {
        Error::Scene {
            location: Box::new(Location {
                file: file.into(),
                field: field.into(),
                subject: None,
                origin: Origin::File,
            }),
            kind,
            message: message.into(),
        }
    }

    /// This error, about `subject` (a scene error; any other is returned as it is).
    pub fn about(mut self, subject: Subject) -> Self {
        if let Error::Scene { location, .. } = &mut self {
            location.subject = Some(subject);
        }
        self
    }

    /// Where the scene is wrong, for a scene error.
    pub fn location(&self) -> Option<&Location> {
        match self {
            Error::Scene { location, .. } => Some(location),
            _ => None,
        }
    }

    /// The error's one line, an override named in `words`: `FILE: FIELD: what is wrong`.
    pub fn render(&self, words: &dyn Vocabulary) -> String {
        match self {
            Error::Scene {
                location, message, ..
            } => {
                let at = match &location.origin {
                    Origin::File => location.field.clone(),
                    Origin::Override { index, assignment } => words.assignment(*index, assignment),
                };
                format!("{}: {at}: {message}", location.file.display())
            }
            Error::Read { file, source } => {
                format!("{}: cannot read scene: {source}", file.display())
            }
            Error::Robot(RobotError::Unheld(u)) => {
                let at = u.line.map_or_else(
                    || u.path.display().to_string(),
                    |l| format!("{}:{l}", u.path.display()),
                );
                let they = tddob_model::pronoun(&u.locks);
                format!(
                    "{at}: {}: {}; hold {they} with {}",
                    u.element,
                    u.message,
                    words.locks(&u.locks)
                )
            }
            Error::Robot(e) => e.to_string(),
        }
    }
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.render(&Plain))
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Read { source, .. } => Some(source),
            Error::Robot(e) => e.source(),
            Error::Scene { .. } => None,
        }
    }
}

impl From<RobotError> for Error {
    fn from(e: RobotError) -> Self {
        Error::Robot(e)
    }
}
