//! Where `package://NAME/…` points: a folder found by its name, or by the `<name>` in its
//! `package.xml`, as ROS finds packages (`rospack`, `ament_index`).

use std::cell::OnceCell;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How deep `package.xml` files are looked for below a folder given as a package path or in
/// `ROS_PACKAGE_PATH`: the folder itself is depth 0, its subfolders depth 1, and so on, so 3
/// reaches `WS/src/GROUP/PKG/package.xml` from a workspace `WS`. As `rospack` does, the search
/// does not descend into a package (a folder with a `package.xml`) or a hidden folder.
pub const PACKAGE_XML_DEPTH: usize = 3;
/// The same for each folder that holds the URDF (its folder and every ancestor): depth 1, the
/// folder and its subfolders, so a URDF inside its package, or beside sibling packages, finds
/// them without a walk of the whole disk.
pub const ANCESTOR_PACKAGE_XML_DEPTH: usize = 1;
/// At most this many folders are listed below one search folder.
pub const MAX_FOLDERS_PER_ROOT: usize = 4096;
/// Largest `package.xml` read, bytes.
const MAX_PACKAGE_XML_BYTES: u64 = 1 << 20;

/// The folders searched for packages, in order, each with its `package.xml` depth.
pub(super) struct Packages {
    roots: Vec<(PathBuf, usize)>,
    /// Package name → folders whose `package.xml` declares it, built on first need.
    index: OnceCell<BTreeMap<String, Vec<PathBuf>>>,
}

/// The `<name>` of a `package.xml` (comments skipped).
fn package_name(text: &str) -> Option<String> {
    let mut rest = text;
    let mut plain = String::new();
    while let Some(start) = rest.find("<!--") {
        plain.push_str(&rest[..start]);
        rest = rest[start..]
            .find("-->")
            .map_or("", |end| &rest[start + end + 3..]);
    }
    plain.push_str(rest);
    let start = plain.find("<name>")? + "<name>".len();
    let end = start + plain[start..].find("</name>")?;
    let name = plain[start..end].trim();
    (!name.is_empty()).then(|| name.to_string())
}

impl Packages {
    /// The search folders: `package_paths`, then the URDF's folder and its ancestors, then
    /// `ROS_PACKAGE_PATH`.
    pub fn new(package_paths: &[PathBuf], urdf_dir: &Path) -> Self {
        let ros: Vec<PathBuf> = std::env::var_os("ROS_PACKAGE_PATH")
            .map(|p| std::env::split_paths(&p).collect())
            .unwrap_or_default();
        // Absolute, so that a message lists where was searched however a path was typed.
        let absolute = |p: &PathBuf| std::path::absolute(p).unwrap_or_else(|_| p.clone());
        let roots = package_paths
            .iter()
            .map(|p| (absolute(p), PACKAGE_XML_DEPTH))
            .chain(
                urdf_dir
                    .ancestors()
                    .map(|p| (p.to_path_buf(), ANCESTOR_PACKAGE_XML_DEPTH)),
            )
            .chain(ros.iter().map(|p| (absolute(p), PACKAGE_XML_DEPTH)))
            .collect();
        Packages {
            roots,
            index: OnceCell::new(),
        }
    }

    /// Every folder that is package `name` by its folder name, in search order:
    /// `ROOT/NAME`, or `ROOT` itself when it is called `NAME`.
    fn by_folder_name(&self, name: &str) -> Vec<PathBuf> {
        let mut found = Vec::new();
        for (root, _) in &self.roots {
            if root.file_name().is_some_and(|n| n == name) {
                found.push(root.clone());
            }
            found.push(root.join(name));
        }
        found
    }

    fn index(&self) -> &BTreeMap<String, Vec<PathBuf>> {
        self.index.get_or_init(|| {
            let mut index: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
            for (root, depth) in &self.roots {
                let mut listed = 0;
                let mut level = vec![root.clone()];
                for d in 0..=*depth {
                    let mut next = Vec::new();
                    for dir in level {
                        let xml = dir.join("package.xml");
                        if xml.is_file() {
                            if let Some(name) = super::read_text(&xml, MAX_PACKAGE_XML_BYTES)
                                .ok()
                                .and_then(|t| package_name(&t))
                            {
                                let dirs = index.entry(name).or_default();
                                if !dirs.contains(&dir) {
                                    dirs.push(dir);
                                }
                            }
                            continue; // a package: not searched further
                        }
                        if d == *depth || listed >= MAX_FOLDERS_PER_ROOT {
                            continue;
                        }
                        let Ok(entries) = std::fs::read_dir(&dir) else {
                            continue;
                        };
                        let mut subfolders: Vec<PathBuf> = entries
                            .filter_map(Result::ok)
                            .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                            .map(|e| e.path())
                            .filter(|p| p.is_dir())
                            .collect();
                        subfolders.sort();
                        subfolders.truncate(MAX_FOLDERS_PER_ROOT - listed);
                        listed += subfolders.len();
                        next.extend(subfolders);
                    }
                    level = next;
                }
            }
            index
        })
    }

    /// The file `relative` in package `name`, or every folder tried.
    pub fn find(&self, name: &str, relative: &str) -> Result<PathBuf, PackageMiss> {
        let named = self.by_folder_name(name);
        if let Some(p) = named.iter().map(|d| d.join(relative)).find(|p| p.is_file()) {
            return Ok(p);
        }
        let declared = self.index().get(name).cloned().unwrap_or_default();
        if let Some(p) = declared
            .iter()
            .map(|d| d.join(relative))
            .find(|p| p.is_file())
        {
            return Ok(p);
        }
        let existing: Vec<PathBuf> = named.into_iter().filter(|d| d.is_dir()).collect();
        if !existing.is_empty() || !declared.is_empty() {
            return Err(PackageMiss::NotInPackage {
                package: name.to_string(),
                relative: relative.to_string(),
                folders: existing.into_iter().chain(declared).collect(),
            });
        }
        Err(PackageMiss::NoPackage {
            package: name.to_string(),
            roots: self.roots.iter().map(|(r, _)| r.clone()).collect(),
        })
    }
}

/// Why `package://NAME/RELATIVE` names no file, with every folder tried.
#[derive(Clone, Debug, PartialEq)]
pub enum PackageMiss {
    /// Folders of the package exist, and none holds the file.
    NotInPackage {
        package: String,
        relative: String,
        folders: Vec<PathBuf>,
    },
    /// No folder of the package was found below any of `roots`.
    NoPackage {
        package: String,
        roots: Vec<PathBuf>,
    },
}

impl std::fmt::Display for PackageMiss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let list = |dirs: &[PathBuf]| {
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        match self {
            PackageMiss::NotInPackage {
                package,
                relative,
                folders,
            } => write!(
                f,
                "`{relative}` is in none of the folders of package `{package}`: {}",
                list(folders)
            ),
            PackageMiss::NoPackage { package, roots } => write!(
                f,
                "no package `{package}` (a folder of that name, or a package.xml with <name>{package}</name>, \
                 searched {PACKAGE_XML_DEPTH} levels deep in the package paths and ROS_PACKAGE_PATH \
                 and {ANCESTOR_PACKAGE_XML_DEPTH} in the URDF's folders) in any folder tried: {}",
                list(roots)
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::package_name;

    #[test]
    fn package_name_skips_comments_and_trims() {
        let xml = "<?xml version=\"1.0\"?><package format=\"3\"><!-- <name>old</name> -->\n  <name>\n  my_robot_description </name><version>1.0</version></package>";
        assert_eq!(package_name(xml).as_deref(), Some("my_robot_description"));
        assert_eq!(package_name("<package></package>"), None);
    }
}
