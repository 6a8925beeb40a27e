//! Where a command writes, checked before the work starts: an observation or a plan that
//! runs for a minute and then cannot save its result has wasted the minute. Each check
//! leaves nothing behind but the folder it was asked to create.

use std::path::Path;

/// Checks that a report folder can be created (or exists) and written into.
pub fn check_dir(dir: &Path, option: &str) -> Result<(), String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("{option} {}: cannot create the folder: {e}", dir.display()))?;
    tempfile::NamedTempFile::new_in(dir).map(drop).map_err(|e| {
        format!(
            "{option} {}: cannot write into the folder: {e}",
            dir.display()
        )
    })
}

/// Checks that a file can be written at `file`: its folder exists and takes files, and
/// the name is not a folder. An existing file is left as it is.
pub fn check_file(file: &Path, option: &str) -> Result<(), String> {
    if file.is_dir() {
        return Err(format!(
            "{option} {}: is a folder, not a file",
            file.display()
        ));
    }
    let parent = match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(format!(
            "{option} {}: the folder {} does not exist",
            file.display(),
            parent.display()
        ));
    }
    if file.exists() {
        return std::fs::OpenOptions::new()
            .append(true)
            .open(file)
            .map(drop)
            .map_err(|e| format!("{option} {}: cannot write: {e}", file.display()));
    }
    tempfile::NamedTempFile::new_in(parent)
        .map(drop)
        .map_err(|e| {
            format!(
                "{option} {}: cannot write into {}: {e}",
                file.display(),
                parent.display()
            )
        })
}

/// The files written, for the line that says where: "fps-report/summary.json,
/// fps-report/paths.json".
pub fn listed(files: &[std::path::PathBuf]) -> String {
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    names.join(", ")
}

/// Writes `text` to `file`, naming the file in any error.
pub fn write(file: &Path, text: &str) -> Result<(), String> {
    std::fs::write(file, text).map_err(|e| format!("{}: {e}", file.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_folder_or_a_folder_as_file_is_refused_naming_the_option() {
        let dir = tempfile::tempdir().unwrap();
        let e = check_file(&dir.path().join("no/such/p.json"), "--out").unwrap_err();
        assert!(
            e.starts_with("--out ") && e.contains("does not exist"),
            "{e}"
        );
        let e = check_file(dir.path(), "--out").unwrap_err();
        assert!(e.contains("is a folder"), "{e}");
        check_file(&dir.path().join("p.json"), "--out").unwrap();
        assert!(
            !dir.path().join("p.json").exists(),
            "the check writes nothing"
        );
        check_dir(&dir.path().join("r"), "--report").unwrap();
        let file = dir.path().join("f");
        std::fs::write(&file, "").unwrap();
        let e = check_dir(&file.join("r"), "--report").unwrap_err();
        assert!(e.contains("cannot create the folder"), "{e}");
    }
}
