//! Where the labelled real-scene photos are. They are third-party photos the project may not
//! redistribute, so they live beside the repository (`../shared/data/real-scenes`), not in it, and
//! the tests on them form a group of their own: it runs when the data is there, and must run when
//! `INVIGORATE_SHARED` names where it is (CI sets it).

use std::path::{Path, PathBuf};

/// The variable that names the shared folder (the one holding `data/real-scenes`).
pub const SHARED_VAR: &str = "INVIGORATE_SHARED";

/// The real-scene folder: under `$INVIGORATE_SHARED` when set (an error naming the path if it is
/// not there), else `shared_beside/data/real-scenes` if that exists, else None.
pub fn locate(shared_beside: &Path) -> Result<Option<PathBuf>, String> {
    match std::env::var_os(SHARED_VAR) {
        Some(s) => {
            let p = PathBuf::from(s).join("data/real-scenes");
            if p.is_dir() {
                Ok(Some(p))
            } else {
                Err(format!(
                    "{}: no such folder ({SHARED_VAR} names the folder that holds data/real-scenes)",
                    p.display()
                ))
            }
        }
        None => {
            let p = shared_beside.join("data/real-scenes");
            Ok(p.is_dir().then_some(p))
        }
    }
}

/// For the real-scene test group, which runs only where the data is (`cfg(real_scenes)`, set by the
/// crates' build scripts; elsewhere its tests are ignored with that reason): the folder, or a panic
/// naming the path it looked at.
pub fn required(shared_beside: &Path) -> PathBuf {
    match locate(shared_beside) {
        Ok(Some(p)) => p,
        Ok(None) => panic!(
            "{}: missing, and {SHARED_VAR} is unset",
            shared_beside.join("data/real-scenes").display()
        ),
        Err(e) => panic!("{e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_named_folder_without_the_data_is_an_error_naming_it_and_none_beside_is_a_skip() {
        // One test touches the variable, so no other test in this binary sees it change.
        let dir = std::env::temp_dir().join(format!("invigorate-shared-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::env::set_var(SHARED_VAR, &dir);
        let e = locate(Path::new("/nonexistent")).unwrap_err();
        assert!(
            e.starts_with(&format!("{}", dir.join("data/real-scenes").display())),
            "{e}"
        );
        std::fs::create_dir_all(dir.join("data/real-scenes")).unwrap();
        assert_eq!(
            locate(Path::new("/nonexistent")).unwrap(),
            Some(dir.join("data/real-scenes"))
        );
        std::env::remove_var(SHARED_VAR);
        assert_eq!(locate(Path::new("/nonexistent")).unwrap(), None);
        assert_eq!(locate(&dir).unwrap(), Some(dir.join("data/real-scenes")));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
