//! One writer per result folder: a run holds an exclusive advisory lock on `run.lock` in its
//! folder from before it claims the folder until it returns, so that a second run into the same
//! folder is refused (naming the holder) instead of running every job a second time.
//!
//! The lock is the operating system's (`flock` on Unix): it belongs to the open file, so it ends
//! with the process however the process ends. A holder killed with SIGKILL leaves `run.lock`
//! behind, unlocked, and the next run takes it: there is no stale lock to clear by hand. The
//! file's text (process id, host, start time) is only for the refusal's message; it is never
//! trusted to decide anything. The file stays after a run; it is removed only when the run that
//! made it is refused the folder (a folder of the user's own files gets nothing of ours). A lock
//! taken on a file that was removed meanwhile is let go and taken again on the file now there, so
//! that two runs never hold two different files of one name.

use std::fs::{File, TryLockError};
use std::io::{Read as _, Seek as _, Write as _};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

/// The lock file's name in a result folder (not a foreign file to [`super::claim`]).
pub const LOCK_FILE: &str = "run.lock";

/// An exclusive hold on a result folder, released when dropped (or when the process ends).
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    path: PathBuf,
    created: bool,
}

impl FolderLock {
    /// Takes `out` (creating it) for this process, or refuses at once when another run holds it,
    /// naming that run as its lock file describes it.
    pub fn take(out: &Path) -> anyhow::Result<FolderLock> {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let path = out.join(LOCK_FILE);
        loop {
            let created = !path.exists();
            let mut file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .with_context(|| format!("opening {}", path.display()))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => bail!(
                    "{} is being written by another run ({}): wait for it to finish or choose \
                     another --out (the lock ends with that process, even if it is killed)",
                    out.display(),
                    holder_of(&mut file)
                ),
                Err(TryLockError::Error(e)) => {
                    return Err(e).with_context(|| format!("locking {}", path.display()));
                }
            }
            if !still_at(&file, &path) {
                // A refused run removed the file between our open and our lock: try again.
                continue;
            }
            file.set_len(0)
                .and_then(|()| file.rewind())
                .and_then(|()| writeln!(file, "{}", holder_line()))
                .and_then(|()| file.flush())
                .with_context(|| format!("writing {}", path.display()))?;
            return Ok(FolderLock {
                _file: file,
                path,
                created,
            });
        }
    }

    /// Lets the folder go after the run was refused it: the lock file is removed if this run
    /// made it, so that a folder the run may not write keeps nothing of it.
    pub fn abandon(self) {
        if self.created {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// The holder's line from its lock file. A holder writes it right after taking the lock, so an
/// empty file is read again for up to half a second before the message settles for "a run that
/// is starting" (two runs started together met that window in CI, and the refusal then named
/// nobody).
fn holder_of(file: &mut File) -> String {
    for _ in 0..50 {
        let mut holder = String::new();
        let _ = file
            .rewind()
            .and_then(|()| file.read_to_string(&mut holder));
        let text = holder.trim();
        if !text.is_empty() {
            return text.to_string();
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    "a run that is starting".to_string()
}

/// Whether `path` still names the open `file` (the same inode on the same device).
#[cfg(unix)]
fn still_at(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt as _;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(open), Ok(named)) => open.dev() == named.dev() && open.ino() == named.ino(),
        _ => false,
    }
}

/// Elsewhere a held file cannot be removed, so the name always holds the open file.
#[cfg(not(unix))]
fn still_at(_: &File, _: &Path) -> bool {
    true
}

/// Who holds a lock, for another run's message: process id, host and start time.
fn holder_line() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|h| h.trim().to_string())
        .ok()
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "an unknown host".into());
    let since = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    format!(
        "process {} on {host}, started at {since} s since the Unix epoch",
        std::process::id()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("xtask-lock-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_second_hold_is_refused_naming_the_first_and_a_released_lock_is_taken_again() {
        let dir = scratch("twice");
        let first = FolderLock::take(&dir).unwrap();
        // flock belongs to the open file, so a second open in this process conflicts as a
        // second process would.
        let refused = FolderLock::take(&dir).unwrap_err().to_string();
        assert!(
            refused.contains(&format!("process {}", std::process::id())),
            "{refused}"
        );
        assert!(refused.contains("another run"), "{refused}");
        drop(first);
        let again = FolderLock::take(&dir).unwrap();
        assert_eq!(again.path, dir.join(LOCK_FILE));
        // Made before this run: abandoning keeps it.
        again.abandon();
        assert!(dir.join(LOCK_FILE).exists());
        let _ = std::fs::remove_dir_all(&dir);
        let fresh = FolderLock::take(&dir).unwrap();
        fresh.abandon();
        assert!(!dir.join(LOCK_FILE).exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
