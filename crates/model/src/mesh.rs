//! Mesh files: their vertices, read within the loader's bounds.

use std::path::Path;

use nalgebra::Vector3;

use crate::{check_declared_counts, read_bytes, MAX_MESH_BYTES};

/// The vertices of every mesh in the STL, OBJ or COLLADA file `path`, scaled by `scale`, in
/// the mesh's frame, m. The file is read as a regular file of at most [`MAX_MESH_BYTES`], and a
/// COLLADA file's declared counts are checked against its size before it is parsed.
pub fn vertices(path: &Path, scale: &Vector3<f64>) -> Result<Vec<Vector3<f64>>, String> {
    let bytes = read_bytes(path, MAX_MESH_BYTES)
        .map_err(|e| format!("{}: cannot read mesh: {e}", path.display()))?;
    if path
        .extension()
        .is_some_and(|x| x.eq_ignore_ascii_case("dae"))
    {
        check_declared_counts(&bytes)
            .map_err(|e| format!("{}: cannot load mesh: {e}", path.display()))?;
    }
    let scene = mesh_loader::Loader::default()
        .load_from_slice(&bytes, path)
        .map_err(|e| format!("{}: cannot load mesh: {e}", path.display()))?;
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
