//! `package://` resolves from the file, not from how its path was typed (issue 28, class 4).
//!
//! The one test of this binary changes the working directory (a process-wide state, so it has
//! the binary to itself): into the URDF's own folder of a ROS package, where a user types
//! `tddob inspect robot.urdf`.

use std::path::{Path, PathBuf};

use tddob_model::{self as robot, Geometry, LoadOptions, RobotModel};

/// Every mesh of the model: (link, resolved path, why it is missing).
fn meshes(model: &RobotModel) -> Vec<(String, PathBuf, Option<String>)> {
    model
        .links
        .iter()
        .flat_map(|l| l.visuals.iter().chain(&l.collisions).map(move |s| (l, s)))
        .filter_map(|(l, s)| match &s.geometry {
            Geometry::Mesh { path, missing, .. } => {
                Some((l.name.clone(), path.clone(), missing.clone()))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn package_uris_resolve_from_the_file_however_its_path_is_typed() {
    let package = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/urdfs/ros_pkg");
    let cube = package.join("meshes/cube.obj").canonicalize().unwrap();
    std::env::set_current_dir(package.join("urdf")).unwrap();
    for typed in [
        PathBuf::from("robot.urdf"),
        PathBuf::from("./robot.urdf"),
        PathBuf::from("../urdf/robot.urdf"),
        package.join("urdf/robot.urdf"),
    ] {
        let model = robot::load(&typed, &LoadOptions::default()).unwrap();
        let found = meshes(&model);
        assert_eq!(found.len(), 3, "{typed:?}");
        for (link, path, missing) in &found {
            assert!(missing.is_none(), "{typed:?} {link}: {missing:?}");
            assert_eq!(path.canonicalize().unwrap(), cube, "{typed:?} {link}");
        }
        // Messages name the file as typed.
        assert_eq!(model.source, typed);
    }
    // A package that is nowhere lists every folder tried, all absolute (typed relative, the
    // list was once empty).
    let text = std::fs::read_to_string("robot.urdf")
        .unwrap()
        .replace("package://ros_pkg/", "package://no_such_pkg/");
    let model = robot::parse(&text, Path::new("robot.urdf"), &LoadOptions::default()).unwrap();
    let (_, _, why) = &meshes(&model)[0];
    let why = why.as_deref().expect("not found");
    let tried = why
        .split("in any folder tried: ")
        .nth(1)
        .unwrap_or_else(|| panic!("{why}"));
    let folders: Vec<&str> = tried.split(", ").collect();
    assert!(folders.len() >= 3, "{why}");
    assert!(folders.iter().all(|f| Path::new(f).is_absolute()), "{why}");
    let here = package.join("urdf").canonicalize().unwrap();
    assert!(folders.contains(&here.to_str().unwrap()), "{why}");
}
