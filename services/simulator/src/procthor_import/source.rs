//! Source access: the databases and the license read from the wheel (a zip archive), the
//! unpacked wheel or `site-packages` directory, or the `procthor/databases` directory itself.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::{DATABASES_DIR, ImportError, SRC_ASSETS};

/// Where the databases are read from.
pub(super) enum Source {
    /// A wheel (zip archive).
    Wheel {
        path: PathBuf,
        archive: zip::ZipArchive<File>,
    },
    /// A directory tree: `databases` holds the JSON files, `root` the `.dist-info` directory.
    Dir { databases: PathBuf, root: PathBuf },
}

impl Source {
    pub(super) fn open(path: &Path) -> Result<Source, ImportError> {
        let read_err = |source| ImportError::Read {
            path: path.to_path_buf(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(read_err)?;
        if meta.is_file() {
            let file = File::open(path).map_err(read_err)?;
            let archive = zip::ZipArchive::new(file).map_err(|source| ImportError::Zip {
                path: path.to_path_buf(),
                source,
            })?;
            return Ok(Source::Wheel {
                path: path.to_path_buf(),
                archive,
            });
        }
        let nested = path.join(DATABASES_DIR);
        if nested.join(SRC_ASSETS).is_file() {
            return Ok(Source::Dir {
                databases: nested,
                root: path.to_path_buf(),
            });
        }
        if path.join(SRC_ASSETS).is_file() {
            // `<root>/procthor/databases` given directly.
            let root = path.join("..").join("..");
            return Ok(Source::Dir {
                databases: path.to_path_buf(),
                root,
            });
        }
        Err(ImportError::NotASource {
            path: path.to_path_buf(),
        })
    }

    /// The wheel or source directory, for error messages.
    fn origin(&self) -> PathBuf {
        match self {
            Source::Wheel { path, .. } => path.clone(),
            Source::Dir { databases, .. } => databases.clone(),
        }
    }

    /// A database file's name as shown in errors: `procthor/databases/<name>`.
    pub(super) fn label(&self, name: &str) -> String {
        format!("{DATABASES_DIR}/{name}")
    }

    /// The raw bytes of database file `name`.
    fn read(&mut self, name: &str) -> Result<Vec<u8>, ImportError> {
        let entry = self.label(name);
        match self {
            Source::Wheel { path, archive } => read_zip_entry(path, archive, &entry),
            Source::Dir { databases, .. } => {
                let file = databases.join(name);
                if !file.is_file() {
                    return Err(ImportError::MissingFile {
                        file: entry,
                        origin: databases.clone(),
                    });
                }
                std::fs::read(&file).map_err(|source| ImportError::Read { path: file, source })
            }
        }
    }

    /// Database file `name`, parsed as `T`.
    pub(super) fn json<T: for<'de> Deserialize<'de>>(
        &mut self,
        name: &str,
    ) -> Result<T, ImportError> {
        let bytes = self.read(name)?;
        serde_json::from_slice(&bytes).map_err(|source| ImportError::Json {
            file: self.label(name),
            source,
        })
    }

    /// The package's license text and version, from `procthor-<version>.dist-info/LICENSE`
    /// (the first such directory in name order).
    pub(super) fn license(&mut self) -> Result<(Vec<u8>, String), ImportError> {
        let origin = self.origin();
        let missing = || ImportError::MissingFile {
            file: "procthor-<version>.dist-info/LICENSE".to_owned(),
            origin: origin.clone(),
        };
        let dist_info = match self {
            Source::Wheel { archive, .. } => archive
                .file_names()
                .filter_map(|n| n.strip_suffix("/LICENSE"))
                .filter(|d| is_procthor_dist_info(d))
                .min()
                .map(str::to_owned),
            Source::Dir { root, .. } => match std::fs::read_dir(&*root) {
                Ok(entries) => entries
                    .filter_map(Result::ok)
                    .filter_map(|e| e.file_name().into_string().ok())
                    .filter(|d| is_procthor_dist_info(d) && root.join(d).join("LICENSE").is_file())
                    .min(),
                Err(_) => None,
            },
        };
        let dist_info = dist_info.ok_or_else(missing)?;
        let version = dist_info
            .strip_prefix("procthor-")
            .and_then(|d| d.strip_suffix(".dist-info"))
            .unwrap_or_default()
            .to_owned();
        let entry = format!("{dist_info}/LICENSE");
        let bytes = match self {
            Source::Wheel { path, archive } => read_zip_entry(path, archive, &entry)?,
            Source::Dir { root, .. } => {
                let file = root.join(&entry);
                std::fs::read(&file).map_err(|source| ImportError::Read { path: file, source })?
            }
        };
        Ok((bytes, version))
    }
}

/// `procthor-<version>.dist-info` (a single path component).
fn is_procthor_dist_info(name: &str) -> bool {
    !name.contains('/') && name.starts_with("procthor-") && name.ends_with(".dist-info")
}

fn read_zip_entry(
    path: &Path,
    archive: &mut zip::ZipArchive<File>,
    entry: &str,
) -> Result<Vec<u8>, ImportError> {
    let mut file = match archive.by_name(entry) {
        Ok(f) => f,
        Err(zip::result::ZipError::FileNotFound) => {
            return Err(ImportError::MissingFile {
                file: entry.to_owned(),
                origin: path.to_path_buf(),
            });
        }
        Err(source) => {
            return Err(ImportError::Zip {
                path: path.to_path_buf(),
                source,
            });
        }
    };
    let mut bytes = Vec::with_capacity(usize::try_from(file.size()).unwrap_or(0));
    file.read_to_end(&mut bytes)
        .map_err(|source| ImportError::Read {
            path: path.join(entry),
            source,
        })?;
    Ok(bytes)
}
