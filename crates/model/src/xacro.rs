//! A xacro file where a URDF was expected: recognised and refused with the command that
//! expands it. Loaded as XML it would be half a robot (its macros unexpanded, its `${…}`
//! names literal), or none.

use std::path::Path;

use super::outline::xacro_markers;
use super::RobotError;

/// The name to expand `path` into: `X.urdf` for `X.urdf.xacro` or `X.xacro`, else
/// `X.expanded.urdf` (never the file itself).
fn expanded_name(path: &Path) -> String {
    let name = path
        .file_name()
        .map_or_else(|| "robot".to_string(), |n| n.to_string_lossy().into_owned());
    match name.strip_suffix(".xacro") {
        Some(stem) if stem.ends_with(".urdf") => stem.to_string(),
        Some(stem) => format!("{stem}.urdf"),
        None => {
            let stem = name.strip_suffix(".urdf").unwrap_or(&name);
            format!("{stem}.expanded.urdf")
        }
    }
}

/// An error when `text` is xacro: its first marker and line, how many there are, and the
/// command (with the `$(arg …)` names it needs) that makes a URDF of it.
pub(super) fn refuse(text: &str, path: &Path) -> Result<(), RobotError> {
    let found = xacro_markers(text);
    let Some((line, first)) = found.first else {
        return Ok(());
    };
    let arguments: String = found
        .arguments
        .iter()
        .map(|a| format!(" {a}:=VALUE"))
        .collect();
    let output = path.with_file_name(expanded_name(path));
    Err(RobotError::Xacro {
        path: path.to_path_buf(),
        line: Some(line),
        message: format!(
            "`{first}` ({} xacro element{}, {} ${{…}}/$(…) expression{}): expand it first with `xacro {}{arguments} > {}` (ROS 2: `ros2 run xacro xacro …`) and load {}",
            found.elements,
            if found.elements == 1 { "" } else { "s" },
            found.expressions,
            if found.expressions == 1 { "" } else { "s" },
            path.display(),
            output.display(),
            output.display(),
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::expanded_name;
    use std::path::Path;

    #[test]
    fn the_expanded_file_is_never_the_source() {
        assert_eq!(expanded_name(Path::new("a/arm.urdf.xacro")), "arm.urdf");
        assert_eq!(expanded_name(Path::new("arm.xacro")), "arm.urdf");
        assert_eq!(expanded_name(Path::new("arm.urdf")), "arm.expanded.urdf");
    }
}
