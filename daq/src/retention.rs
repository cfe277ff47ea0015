//! Files that do not fill the disk: `[output] max_total_bytes` and `min_free_bytes`.
//! The oldest complete recordings of the recorder's folder are deleted to keep within
//! them: this run's files once they are finished, and another run's only with
//! `delete_other_runs = true`. Never the open file, never one still being finished,
//! never a file whose name is not a recording of this prefix. Each deletion is an
//! event and a log line. A disk that fills anyway behaves as before (the writer fails
//! and, with `resume_after_error_s`, resumes once there is space).

use std::path::{Path, PathBuf};

/// The limits, from `[output]`.
#[derive(Debug, Clone)]
pub struct Limits {
    /// The folder.
    pub dir: PathBuf,
    /// Its recordings are `<prefix>-*.mcap`.
    pub prefix: String,
    /// The folder's recordings together at most this many bytes.
    pub max_total_bytes: Option<u64>,
    /// At least this much free space on the folder's file system, bytes.
    pub min_free_bytes: Option<u64>,
    /// Delete other runs' recordings too.
    pub delete_other_runs: bool,
}

/// One file deleted, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Deleted {
    /// The file.
    pub path: PathBuf,
    /// Its size, bytes.
    pub bytes: u64,
    /// Why, for the event.
    pub why: String,
}

impl Limits {
    /// Whether any limit is set.
    pub fn any(&self) -> bool {
        self.max_total_bytes.is_some() || self.min_free_bytes.is_some()
    }

    /// Whether `name` is a recording of this prefix (`<prefix>-…-NNN.mcap`).
    fn is_recording(&self, name: &str) -> bool {
        name.strip_prefix(&self.prefix).is_some_and(|r| r.starts_with('-')) && name.ends_with(".mcap")
    }

    /// Delete what the limits ask for. `finished`: this run's complete files, oldest
    /// first; `ours`: every file of this run (so the others are another run's). Returns
    /// what was deleted, and a warning when the limits cannot be met with what may be
    /// deleted.
    pub fn apply(&self, finished: &[PathBuf], ours: &[PathBuf]) -> (Vec<Deleted>, Option<String>) {
        let mut out = Vec::new();
        if !self.any() {
            return (out, None);
        }
        // The folder's recordings of this prefix, with their sizes.
        let mut all: Vec<(PathBuf, u64)> = match std::fs::read_dir(&self.dir) {
            Ok(d) => d
                .filter_map(|e| e.ok())
                .filter(|e| e.file_name().to_str().is_some_and(|n| self.is_recording(n)))
                .filter_map(|e| Some((e.path(), e.metadata().ok()?.len())))
                .collect(),
            Err(e) => return (out, Some(format!("{}: cannot list the folder: {e}", self.dir.display()))),
        };
        // Names start with the UTC time of their start: their order is their age.
        all.sort();
        let mut total: u64 = all.iter().map(|(_, n)| n).sum();
        let mut free = self.min_free_bytes.and_then(|_| free_bytes(&self.dir));
        // Deletable, oldest first: other runs' (with the setting), then this run's
        // finished files in the order they were written.
        let mut candidates: Vec<(PathBuf, u64)> = Vec::new();
        if self.delete_other_runs {
            candidates.extend(all.iter().filter(|(p, _)| !ours.contains(p)).cloned());
        }
        candidates.extend(finished.iter().filter_map(|p| all.iter().find(|(q, _)| q == p).cloned()));
        let over_total = |total: u64| self.max_total_bytes.is_some_and(|m| total > m);
        let under_free = |free: Option<u64>| self.min_free_bytes.zip(free).is_some_and(|(m, f)| f < m);
        let mut candidates = candidates.into_iter();
        while over_total(total) || under_free(free) {
            let Some((path, bytes)) = candidates.next() else {
                let why = if over_total(total) {
                    format!(
                        "the folder's recordings take {total} bytes, over max_total_bytes = {}, and nothing more may \
                         be deleted (the open file{})",
                        self.max_total_bytes.unwrap_or(0),
                        if self.delete_other_runs { "" } else { " and other runs' files: delete_other_runs = false" }
                    )
                } else {
                    format!(
                        "{} bytes free, under min_free_bytes = {}, and nothing more may be deleted (the open file{})",
                        free.unwrap_or(0),
                        self.min_free_bytes.unwrap_or(0),
                        if self.delete_other_runs { "" } else { " and other runs' files: delete_other_runs = false" }
                    )
                };
                return (out, Some(why));
            };
            let why = if over_total(total) {
                format!("the folder's recordings took {total} bytes, over max_total_bytes")
            } else {
                format!("{} bytes free, under min_free_bytes", free.unwrap_or(0))
            };
            match std::fs::remove_file(&path) {
                Ok(()) => {
                    total -= bytes;
                    free = free.map(|f| f + bytes);
                    out.push(Deleted { path, bytes, why });
                }
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => total -= bytes,
                Err(e) => {
                    return (out, Some(format!("{}: cannot delete: {e}", path.display())));
                }
            }
        }
        (out, None)
    }
}

/// Bytes free to an unprivileged writer on the file system of `dir`.
pub fn free_bytes(dir: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    // SAFETY: statvfs writes into the zeroed struct it is given; the path is a valid
    // NUL-terminated string that outlives the call.
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::statvfs(c.as_ptr(), &mut s) };
    (r == 0).then(|| s.f_bavail as u64 * s.f_frsize as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(dir: &Path, name: &str, bytes: usize) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, vec![0u8; bytes]).unwrap();
        p
    }

    /// Over max_total_bytes, the oldest of this run's finished files go first, then
    /// the next, until the folder is within it; the open file, another run's file and
    /// a file of another prefix stay.
    #[test]
    fn the_oldest_finished_files_go_first_and_only_they() {
        let d = tempfile::tempdir().unwrap();
        let other_run = file(d.path(), "rig-20260101T000000Z-001.mcap", 1000);
        let other_prefix = file(d.path(), "bus-20260101T000000Z-001.mcap", 5000);
        let a = file(d.path(), "rig-20261224T100000Z-001.mcap", 1000);
        let b = file(d.path(), "rig-20261224T100100Z-002.mcap", 1000);
        let open = file(d.path(), "rig-20261224T100200Z-003.mcap", 1000);
        let limits = Limits {
            dir: d.path().into(),
            prefix: "rig".into(),
            max_total_bytes: Some(2500),
            min_free_bytes: None,
            delete_other_runs: false,
        };
        let ours = [a.clone(), b.clone(), open.clone()];
        let (gone, warn) = limits.apply(&[a.clone(), b.clone()], &ours);
        // 4000 bytes of this prefix, over 2500: a goes (3000 left, still over), then b.
        assert_eq!(gone.iter().map(|g| g.path.clone()).collect::<Vec<_>>(), [a.clone(), b.clone()]);
        assert!(gone[0].why.contains("4000 bytes, over max_total_bytes"), "{}", gone[0].why);
        assert_eq!(warn, None);
        assert!(open.exists() && other_run.exists() && other_prefix.exists());
        // With the other run allowed, it goes first (it is the oldest).
        let c = file(d.path(), "rig-20261224T100300Z-004.mcap", 1000);
        let limits = Limits { delete_other_runs: true, max_total_bytes: Some(1500), ..limits };
        let ours = [open.clone(), c.clone()];
        let (gone, warn) = limits.apply(std::slice::from_ref(&open), &ours);
        assert_eq!(gone.iter().map(|g| g.path.clone()).collect::<Vec<_>>(), [other_run.clone(), open.clone()]);
        assert_eq!(warn, None);
        assert!(c.exists() && other_prefix.exists());
        // Nothing left to delete and still over: a warning, nothing removed.
        let (gone, warn) = Limits { max_total_bytes: Some(10), ..limits }.apply(&[], std::slice::from_ref(&c));
        assert!(gone.is_empty() && warn.unwrap().contains("nothing more may be deleted"));
        assert!(c.exists());
    }

    /// Under min_free_bytes (a limit above what any disk here has), every finished
    /// file goes, the open one stays, and the warning says why.
    #[test]
    fn free_space_below_the_minimum_deletes_the_finished_files() {
        let d = tempfile::tempdir().unwrap();
        let a = file(d.path(), "rig-20261224T100000Z-001.mcap", 100);
        let open = file(d.path(), "rig-20261224T100100Z-002.mcap", 100);
        assert!(free_bytes(d.path()).unwrap() > 0);
        let limits = Limits {
            dir: d.path().into(),
            prefix: "rig".into(),
            max_total_bytes: None,
            min_free_bytes: Some(u64::MAX / 2),
            delete_other_runs: false,
        };
        let (gone, warn) = limits.apply(std::slice::from_ref(&a), &[a.clone(), open.clone()]);
        assert_eq!(gone.len(), 1);
        assert!(gone[0].why.contains("under min_free_bytes"));
        assert!(warn.unwrap().contains("under min_free_bytes"));
        assert!(!a.exists() && open.exists());
    }
}
