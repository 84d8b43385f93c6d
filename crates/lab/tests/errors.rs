//! The lab's errors are data: a location (file, field, joint or link, where the text came
//! from), a kind and the source error, worded by the front end's vocabulary and never with a
//! front end's flags.

use std::error::Error as _;
use std::path::{Path, PathBuf};

use tddob_lab::error::{Kind, Location, Origin, ReadError, Subject, Vocabulary};
use tddob_lab::{build, scene, Error};

fn scene_file(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(relative)
}

const PLANT2: &str = "scenes/paper/plant2-damped.toml";
const PANDA: &str = "scenes/arms/panda-payload.toml";

/// The location and kind of the error building `relative` with `overrides`.
fn refused(relative: &str, overrides: &[&str]) -> (Location, Kind, Error) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let e = match scene::load(&scene_file(relative), &overrides) {
        Ok(loaded) => build(&loaded).err().expect("the scene is refused"),
        Err(e) => e,
    };
    match &e {
        Error::Scene { location, kind, .. } => ((**location).clone(), *kind, e),
        other => panic!("expected a scene error, got {other}"),
    }
}

#[test]
fn an_unknown_joint_names_the_joint_as_data() {
    let (location, kind, _) = refused(PLANT2, &["reference.z={type=\"hold\", value=0.0}"]);
    assert_eq!(kind, Kind::UnknownName);
    assert_eq!(location.field, "reference.z");
    assert_eq!(location.subject, Some(Subject::Joint("z".into())));
    assert_eq!(location.origin, Origin::File);
    assert_eq!(location.file, scene_file(PLANT2));
}

#[test]
fn an_unknown_link_names_the_link_as_data() {
    let (location, kind, _) = refused(PANDA, &["payload.0.link=\"panda_link99\""]);
    assert_eq!(kind, Kind::UnknownName);
    assert_eq!(location.field, "payload[0].link");
    assert_eq!(location.subject, Some(Subject::Link("panda_link99".into())));
}

#[test]
fn range_and_finiteness_are_kinds() {
    assert_eq!(refused(PLANT2, &["controller.kd=-1"]).1, Kind::OutOfRange);
    assert_eq!(refused(PLANT2, &["controller.kd=nan"]).1, Kind::NotFinite);
    assert_eq!(
        refused(PLANT2, &["sensors.actuation_delay=300"]).1,
        Kind::TooLarge
    );
}

/// A front end's words for an override.
struct Keyword;

impl Vocabulary for Keyword {
    fn assignment(&self, index: usize, assignment: &str) -> String {
        format!("set[{index}]={assignment:?}")
    }
}

#[test]
fn an_override_is_located_by_its_index_and_worded_by_the_front_end() {
    let (location, kind, e) = refused(PLANT2, &["controller.kp=50", "controller"]);
    assert_eq!(kind, Kind::Override);
    assert_eq!(
        location.origin,
        Origin::Override {
            index: 1,
            assignment: "controller".into()
        }
    );
    let file = scene_file(PLANT2).display().to_string();
    assert_eq!(
        e.render(&Keyword),
        format!("{file}: set[1]=\"controller\": expected key=value")
    );
    // The lab's own words name no front end's flag.
    assert_eq!(
        e.to_string(),
        format!("{file}: override `controller`: expected key=value")
    );
    assert!(!e.to_string().contains("--"), "{e}");
}

#[test]
fn an_unreadable_scene_keeps_the_operating_systems_error() {
    let missing = scene_file("scenes/no-such-scene.toml");
    let e = scene::load(&missing, &[]).unwrap_err();
    let Error::Read {
        file,
        source: ReadError::Io(io),
    } = &e
    else {
        panic!("expected a read error, got {e}");
    };
    assert_eq!(file, &missing);
    assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
    assert!(e.source().is_some());
    assert!(e.to_string().contains("cannot read scene"), "{e}");
}
