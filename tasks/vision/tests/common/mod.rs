//! Paths the vision tests share.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The project's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A file the repository ships for the tests (tests/data/ of this crate); missing, it fails the
/// test by name.
pub fn data(sub: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(sub);
    assert!(p.exists(), "{}: missing from the repository", p.display());
    p
}

/// The real-scene group's data, the folder of labelled photos (the group's tests are ignored where
/// it is not); a folder named by INVIGORATE_SHARED without them fails by name.
pub fn real_scenes() -> PathBuf {
    invigorate_vision::real_scenes::required(&root().join("../shared"))
}

/// A file of the shared folder that holds `scenes` (references computed on those photos);
/// missing, it fails the test by name.
pub fn beside_scenes(scenes: &Path, sub: &str) -> PathBuf {
    let p = scenes.join("../..").join(sub);
    assert!(
        p.exists(),
        "{}: missing from the shared folder",
        p.display()
    );
    p
}

/// Reads a text file, failing with its path.
pub fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

pub fn weights() -> PathBuf {
    root().join("weights/nanodet-coco.safetensors")
}
