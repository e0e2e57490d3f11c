//! The upload files this server wrote (`DIR/uploads/upload-N.stl`): kept are the current mesh, the
//! [`KEEP_UPLOADS`] most recent others (the command lines shown for them name them) and any that
//! work in progress still reads ([`Pin`]); older ones are deleted, so a long session's folder
//! stays small. Files the server did not write in this run are never touched.

use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Upload files kept besides the current mesh and the pinned ones.
pub const KEEP_UPLOADS: usize = 4;

/// Paths held by work in progress, each with its number of holders.
#[derive(Default, Clone)]
struct Pins(Arc<Mutex<BTreeMap<PathBuf, usize>>>);

impl Pins {
    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<PathBuf, usize>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// Keeps one file from being deleted until dropped (a preview or job reading that mesh).
pub struct Pin {
    pins: Pins,
    path: PathBuf,
}

impl Drop for Pin {
    fn drop(&mut self) {
        let mut m = self.pins.lock();
        if let Some(n) = m.get_mut(&self.path) {
            *n -= 1;
            if *n == 0 {
                m.remove(&self.path);
            }
        }
    }
}

/// This server's upload files, the oldest first, and the pins on them.
#[derive(Default)]
pub struct Uploads {
    written: Mutex<VecDeque<PathBuf>>,
    pins: Pins,
}

impl Uploads {
    /// Hold `path` until the pin is dropped. Taken under the lock of the current mesh, as
    /// [`Uploads::added`] runs, so no file can be read after its deletion was decided.
    pub fn pin(&self, path: &Path) -> Pin {
        *self.pins.lock().entry(path.to_path_buf()).or_insert(0) += 1;
        Pin {
            pins: self.pins.clone(),
            path: path.to_path_buf(),
        }
    }

    /// Note the new upload file `path`, then delete the files no longer kept (`current` is the
    /// current mesh). Run under the lock of the current mesh.
    pub fn added(&self, path: PathBuf, current: &Path) {
        let mut written = self.written.lock().unwrap_or_else(|e| e.into_inner());
        written.push_back(path);
        let pins = self.pins.lock();
        let mut others = 0;
        let mut kept = VecDeque::new();
        for p in written.drain(..).rev() {
            let keep = p == current || pins.contains_key(&p) || {
                others += 1;
                others <= KEEP_UPLOADS
            };
            if keep {
                kept.push_front(p);
                continue;
            }
            match std::fs::remove_file(&p) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => {
                    // Kept on the list: the next upload tries again.
                    eprintln!(
                        "buoyant ui: cannot delete the old upload: {}: {e}",
                        p.display()
                    );
                    kept.push_front(p);
                }
            }
        }
        *written = kept;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn the_current_the_latest_and_the_pinned_uploads_are_kept() {
        let dir = tempfile::tempdir().unwrap();
        let up = Uploads::default();
        let file = |n: u32| dir.path().join(format!("upload-{n}.stl"));
        // Not this server's: never deleted.
        std::fs::write(dir.path().join("mine.stl"), b"x").unwrap();
        let mut held = None;
        for n in 1..=8 {
            std::fs::write(file(n), b"x").unwrap();
            // A job started on upload 2 still reads it.
            if n == 2 {
                held = Some(up.pin(&file(2)));
            }
            up.added(file(n), &file(n));
        }
        let want = [2, 4, 5, 6, 7, 8].map(|n| format!("upload-{n}.stl"));
        let mut want: Vec<String> = want.into_iter().collect();
        want.insert(0, "mine.stl".into());
        assert_eq!(names(dir.path()), want);
        // Two holders of one file: it stays until both let go.
        let again = up.pin(&file(2));
        drop(held);
        std::fs::write(file(9), b"x").unwrap();
        up.added(file(9), &file(9));
        assert!(file(2).exists(), "deleted while still held");
        drop(again);
        // The current mesh need not be the newest: a slower upload finishing last.
        std::fs::write(file(10), b"x").unwrap();
        up.added(file(10), &file(5));
        let want = ["mine.stl", "upload-10.stl", "upload-5.stl", "upload-7.stl"];
        let mut want: Vec<String> = want.into_iter().map(String::from).collect();
        want.extend(["upload-8.stl".into(), "upload-9.stl".into()]);
        want.sort();
        assert_eq!(names(dir.path()), want);
    }

    #[test]
    fn old_uploads_are_deleted_unless_a_job_still_reads_them() {
        use crate::ui::{DEFAULT_MAX_UPLOAD_BYTES, State, UiOptions, api};
        let dir = tempfile::tempdir().unwrap();
        let uploads = dir.path().join("uploads");
        std::fs::create_dir_all(&uploads).unwrap();
        let opts = UiOptions {
            mesh: None,
            out: dir.path().to_path_buf(),
            listen: [127, 0, 0, 1].into(),
            port: 0,
            max_upload_bytes: DEFAULT_MAX_UPLOAD_BYTES,
            load: Default::default(),
            stop: Default::default(),
        };
        let state = State::new(opts, 0, None);
        let cube = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/cube_unit.stl"
        ))
        .unwrap();
        api::upload(&state, &cube).unwrap();
        // What a design job started now holds until it ends.
        let job = state.current().unwrap();
        for _ in 0..6 {
            api::upload(&state, &cube).unwrap();
        }
        let of = |ns: &[u32]| -> Vec<String> {
            let mut v: Vec<String> = ns.iter().map(|n| format!("upload-{n}.stl")).collect();
            v.sort();
            v
        };
        assert_eq!(names(&uploads), of(&[1, 3, 4, 5, 6, 7]));
        drop(job);
        api::upload(&state, &cube).unwrap();
        assert_eq!(names(&uploads), of(&[4, 5, 6, 7, 8]));
        assert!(state.current().unwrap().path.ends_with("upload-8.stl"));
    }
}
