//! File helpers: atomic writes, so a failed run never leaves a half-written output behind.
//!
//! Modes (Unix): every written file gets `0666 & !umask`, as a plain `File::create` would (0644
//! under the usual umask 022), so a second user of a shared shop PC can open the outputs. A file
//! that is replaced gets that mode too, not the old file's: the outputs are regenerated on every
//! run and their modes do not depend on what an earlier run (or a `chmod`) left behind.

use std::io::Write;
use std::path::Path;

use crate::{Error, Result};

/// Write `bytes` to `path` atomically: into a temporary file in the same folder, then renamed over
/// `path`. On any error the previous content of `path` is left intact. The file's mode is
/// `0666 & !umask` on Unix (see the module doc).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut builder = tempfile::Builder::new();
    builder.prefix(".buoyant-").suffix(".tmp");
    // The temporary file is created with 0600 by default, and the rename keeps that mode. Asking
    // for 0666 at creation lets the kernel apply the umask (and a folder's default ACL) in the
    // same open() as `File::create` does: no umask read, no `unsafe`, no window where the
    // process umask is changed, and nothing to fix after the rename.
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    let mut tmp = builder.tempfile_in(dir).map_err(|e| Error::io(dir, e))?;
    tmp.write_all(bytes).map_err(|e| Error::io(path, e))?;
    tmp.as_file().sync_all().map_err(|e| Error::io(path, e))?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// Check, before any work, that `dir` can be the output folder: a folder, or a path not there
/// yet whose nearest existing ancestor is a folder (it is created when the results are written).
pub fn check_out_folder(dir: &Path) -> Result<()> {
    let mut at = dir;
    loop {
        match std::fs::metadata(at) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(_) if at == dir => {
                return Err(Error::Invalid(format!(
                    "--out {}: is a file, not a folder; name a folder (it is created if missing) \
                     or move the file away",
                    dir.display()
                )));
            }
            Ok(_) => {
                return Err(Error::Invalid(format!(
                    "--out {}: {} is a file, so the folder cannot be created there; name \
                     another folder",
                    dir.display(),
                    at.display()
                )));
            }
            // Not there yet (or under a file: the ancestor check below names it).
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
                ) =>
            {
                match at.parent() {
                    Some(p) if !p.as_os_str().is_empty() => at = p,
                    _ => return Ok(()),
                }
            }
            Err(e) => return Err(Error::io(at, e)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_folders_are_checked_before_work() {
        let d = tempfile::tempdir().unwrap();
        assert!(check_out_folder(d.path()).is_ok());
        assert!(check_out_folder(&d.path().join("new/deeper")).is_ok());
        assert!(check_out_folder(Path::new("relative-new-folder")).is_ok());
        let f = d.path().join("a-file");
        std::fs::write(&f, b"x").unwrap();
        let e = check_out_folder(&f).unwrap_err().to_string();
        assert!(e.contains("is a file, not a folder"), "{e}");
        let e = check_out_folder(&f.join("sub")).unwrap_err().to_string();
        assert!(e.contains("cannot be created"), "{e}");
    }

    #[test]
    fn replaces_and_leaves_no_temp() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("out.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
    }

    #[test]
    fn failure_keeps_old_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("out.txt");
        write_atomic(&p, b"old").unwrap();
        // A directory in the way of the target makes the rename fail.
        let blocked = d.path().join("dir");
        std::fs::create_dir(&blocked).unwrap();
        std::fs::write(blocked.join("x"), b"x").unwrap();
        assert!(write_atomic(&blocked, b"new").is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
    }

    #[cfg(unix)]
    #[test]
    fn mode_is_that_of_a_plain_create() {
        use std::os::unix::fs::PermissionsExt;
        let d = tempfile::tempdir().unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        // The reference: what `File::create` gives under this process's umask.
        let plain = d.path().join("plain.txt");
        std::fs::File::create(&plain).unwrap();
        let p = d.path().join("out.txt");
        write_atomic(&p, b"one").unwrap();
        assert_eq!(mode(&p), mode(&plain));
        // A replaced file gets the same mode, whatever the old one had.
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(mode(&p), mode(&plain));
    }
}
