//! Paths the vision tests share.
#![allow(dead_code)]

use std::path::PathBuf;

/// The project's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `sub` inside the shared folder beside the project (INVIGORATE_SHARED overrides where that is);
/// the references and the real scenes live there, and a missing one fails the test by name.
pub fn shared(sub: &str) -> PathBuf {
    let s = std::env::var_os("INVIGORATE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared"));
    let p = s.join(sub);
    assert!(
        p.exists(),
        "{}: missing from the shared folder",
        p.display()
    );
    p
}

pub fn weights() -> PathBuf {
    root().join("weights/nanodet-coco.safetensors")
}
