//! Mesh files: their vertices, read within the loader's bounds.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use crate::{read_bytes, ReadError, MAX_MESH_BYTES};

/// Why a mesh file's vertices were not read. Each names the file.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("{}: cannot read mesh: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: ReadError,
    },
    /// A COLLADA file declares `count` elements in `size` bytes: every element takes at least
    /// one byte of text, so a larger count is a lie the parser would allocate for.
    #[error("{}: cannot load mesh: declares count=\"{count}\" in a file of {size} bytes", path.display())]
    DeclaredCount {
        path: PathBuf,
        count: u64,
        size: usize,
    },
    /// The mesh parser's error.
    #[error("{}: cannot load mesh: {source}", path.display())]
    Load {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// The first element count a COLLADA file declares (`count="N"`) that is larger than the
/// file, if one is.
fn overstated_count(bytes: &[u8]) -> Option<u64> {
    let text = String::from_utf8_lossy(bytes);
    text.split("count=\"").skip(1).find_map(|part| {
        let digits: String = part.chars().take_while(char::is_ascii_digit).collect();
        digits
            .parse::<u64>()
            .ok()
            .filter(|count| *count > bytes.len() as u64)
    })
}

/// The vertices of every mesh in the STL, OBJ or COLLADA file `path`, scaled by `scale`, in
/// the mesh's frame, m. The file is read as a regular file of at most [`MAX_MESH_BYTES`], and a
/// COLLADA file's declared counts are checked against its size before it is parsed.
pub fn vertices(path: &Path, scale: &Vector3<f64>) -> Result<Vec<Vector3<f64>>, MeshError> {
    let bytes = read_bytes(path, MAX_MESH_BYTES).map_err(|source| MeshError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let collada = path
        .extension()
        .is_some_and(|x| x.eq_ignore_ascii_case("dae"));
    if let Some(count) = overstated_count(&bytes).filter(|_| collada) {
        return Err(MeshError::DeclaredCount {
            path: path.to_path_buf(),
            count,
            size: bytes.len(),
        });
    }
    let scene = mesh_loader::Loader::default()
        .load_from_slice(&bytes, path)
        .map_err(|source| MeshError::Load {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(scene
        .meshes
        .iter()
        .flat_map(|m| m.vertices.iter())
        .map(|v| {
            Vector3::new(
                f64::from(v[0]) * scale.x,
                f64::from(v[1]) * scale.y,
                f64::from(v[2]) * scale.z,
            )
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file of `bytes` named `name` in a folder of this test's own.
    fn file(name: &str, bytes: &[u8]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("tddob-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }

    #[test]
    fn a_collada_count_larger_than_its_file_is_refused_before_parsing() {
        let path = file(
            "lie.dae",
            br#"<float_array count="1000000000">0 0 0</float_array>"#,
        );
        let e = vertices(&path, &Vector3::repeat(1.0)).unwrap_err();
        assert!(
            matches!(
                e,
                MeshError::DeclaredCount {
                    count: 1_000_000_000,
                    size: 51,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e
            .to_string()
            .ends_with("declares count=\"1000000000\" in a file of 51 bytes"));
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }

    #[test]
    fn a_missing_mesh_keeps_the_operating_systems_error() {
        let path = std::env::temp_dir().join("tddob-no-such-mesh.stl");
        let e = vertices(&path, &Vector3::repeat(1.0)).unwrap_err();
        let MeshError::Read {
            source: ReadError::Io(io),
            ..
        } = &e
        else {
            panic!("expected a read error, got {e}");
        };
        assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
        assert!(std::error::Error::source(&e).is_some());
    }
}
