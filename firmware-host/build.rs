//! Whether the real-scene test group can run here: the labelled photos beside the repository
//! (`../../shared/data/real-scenes` from this crate), or a folder named by INVIGORATE_SHARED. Where neither
//! is, the group's tests are ignored with the reason (`cfg(real_scenes)` unset), so a plain clone's
//! `cargo test` says what it did not run.

fn main() {
    println!("cargo:rustc-check-cfg=cfg(real_scenes)");
    println!("cargo:rerun-if-env-changed=INVIGORATE_SHARED");
    let beside =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/real-scenes");
    println!("cargo:rerun-if-changed={}", beside.display());
    if std::env::var_os("INVIGORATE_SHARED").is_some() || beside.is_dir() {
        println!("cargo:rustc-cfg=real_scenes");
    }
}
