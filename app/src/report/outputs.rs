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

/// Checks a status database directory given with `option` before any work: a plain
/// file, a missing parent folder or a directory the controller cannot write is an
/// error naming the option and the path. A directory that does not exist is an error
/// too unless `create` (the commands that run a controller session make a fresh database
/// on first use; `fps fpu --db` checks against one a controller kept, and a fresh one
/// would pass every check): then `Ok(Some(note))` says that a new one will be made, for
/// the command to print, so a mistyped path is never a silent fresh start.
pub fn check_db(dir: &Path, option: &str, create: bool) -> Result<Option<String>, String> {
    let shown = dir.display();
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => Err(format!(
            "{option} {shown}: not a directory (a status database is a directory holding data.mdb)"
        )),
        Ok(_) => {
            let data = dir.join("data.mdb");
            if !data.exists() {
                if !create {
                    return Err(format!(
                        "{option} {shown}: no status database there (no data.mdb)"
                    ));
                }
                return writable(dir, option).map(|()| {
                    Some(format!(
                        "{option} {shown}: no status database there yet; a new one is made (every FPU new to it)"
                    ))
                });
            }
            // (Read-only files or folder: LMDB needs both.)
            std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .open(&data)
                .map_err(|e| {
                    format!("{option} {}: cannot open for writing: {e}", data.display())
                })?;
            writable(dir, option).map(|()| None)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if !create {
                return Err(format!(
                    "{option} {shown}: does not exist (give the directory of an existing status database)"
                ));
            }
            let parent = match dir.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            if !parent.is_dir() {
                return Err(format!(
                    "{option} {shown}: the folder {} does not exist",
                    parent.display()
                ));
            }
            writable(parent, option)
                .map_err(|e| format!("{e} (to make the database {shown} in it)"))?;
            Ok(Some(format!(
                "{option} {shown}: no status database there yet; a new one is made (every FPU new to it)"
            )))
        }
        Err(e) => Err(format!("{option} {shown}: {e}")),
    }
}

/// Whether a file can be made in `dir` (and is removed again).
fn writable(dir: &Path, option: &str) -> Result<(), String> {
    tempfile::NamedTempFile::new_in(dir)
        .map(drop)
        .map_err(|e| format!("{option} {}: cannot write into it: {e}", dir.display()))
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

    #[test]
    fn a_status_database_that_is_a_file_missing_or_mistyped_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("f");
        std::fs::write(&file, "").unwrap();
        let e = check_db(&file, "--db", true).unwrap_err();
        assert!(
            e.starts_with("--db ") && e.contains("not a directory"),
            "{e}"
        );
        let e = check_db(&dir.path().join("no"), "--db", false).unwrap_err();
        assert!(e.contains("does not exist"), "{e}");
        let e = check_db(&dir.path().join("no/such/db"), "--db", true).unwrap_err();
        assert!(e.contains("does not exist"), "{e}");
        let note = check_db(&dir.path().join("db"), "--db", true).unwrap();
        assert!(note.unwrap().contains("a new one is made"));
        assert!(!dir.path().join("db").exists(), "the check makes nothing");
        let e = check_db(dir.path(), "--db", false).unwrap_err();
        assert!(e.contains("no data.mdb"), "{e}");
    }
}
