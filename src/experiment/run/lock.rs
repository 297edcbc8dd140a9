//! A folder taken by a running process (docs/study.md, "Many processes on one study"): a
//! lock file in it holding the process's pid, host and start, made with `create_new` (so
//! two processes cannot both make it), removed when the holder lets go (or ends: a lock
//! whose process is gone is stale and is taken over, saying so). Hand-written: an
//! advisory `flock` would not name its holder, and the file must say who holds it.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The lock file a run folder holds while a process runs it.
pub const RUN_LOCK: &str = "wetdem.lock";

/// A held lock: the file is removed when this is dropped.
#[derive(Debug)]
pub struct Lock {
    path: PathBuf,
    /// the stale holder this lock was taken over from, if any
    pub took_over: Option<Holder>,
}

/// Who holds a lock, as its file says.
#[derive(Debug, Clone, PartialEq)]
pub struct Holder {
    pub pid: u32,
    pub host: String,
    /// seconds since the Unix epoch
    pub since: u64,
}

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "process {} on host {} (since {} s ago)", self.pid, self.host, now().saturating_sub(self.since))
    }
}

fn now() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs())
}

/// This machine's name (for telling another host's lock from a stale one of ours).
pub fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// Whether process `pid` of this host is alive: Some where the system says (/proc), None
/// where it cannot tell.
fn alive(pid: u32) -> Option<bool> {
    Path::new("/proc/self").exists().then(|| Path::new(&format!("/proc/{pid}")).exists())
}

fn read_holder(path: &Path) -> Option<Holder> {
    let text = std::fs::read_to_string(path).ok()?;
    let field = |k: &str| text.lines().find_map(|l| l.strip_prefix(k)).map(str::trim);
    Some(Holder {
        pid: field("pid=")?.parse().ok()?,
        host: field("host=")?.to_string(),
        since: field("since=")?.parse().ok()?,
    })
}

/// Why a lock was not taken.
#[derive(Debug)]
pub enum Refused {
    /// a live process holds it (or one on another host, which cannot be checked)
    Held(Holder),
    Io(std::io::Error),
}

impl Lock {
    /// Take the lock at `path`, or say who holds it. A holder of this host whose process
    /// is gone is stale: its lock is taken over (`took_over`).
    pub fn take(path: &Path) -> Result<Lock, Refused> {
        let me = Holder { pid: std::process::id(), host: host(), since: now() };
        for _ in 0..3 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(path) {
                Ok(mut f) => {
                    write!(f, "pid={}\nhost={}\nsince={}\n", me.pid, me.host, me.since).map_err(Refused::Io)?;
                    return Ok(Lock { path: path.to_path_buf(), took_over: None });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(Refused::Io(e)),
            }
            // A lock being written this instant reads as no holder: wait for its lines.
            let Some(h) = read_holder(path).or_else(|| {
                std::thread::sleep(Duration::from_millis(50));
                read_holder(path)
            }) else {
                continue;
            };
            if h.host != me.host || alive(h.pid) != Some(false) {
                return Err(Refused::Held(h));
            }
            // Stale: move it aside under a name of our own, then check that what moved is
            // the stale lock (another process may have taken it over first) before taking it.
            let aside = path.with_extension(format!("stale-{}", me.pid));
            if std::fs::rename(path, &aside).is_ok() {
                if read_holder(&aside).as_ref() == Some(&h) {
                    std::fs::remove_file(&aside).ok();
                    let mut lock = Lock::take(path)?;
                    lock.took_over = Some(h);
                    return Ok(lock);
                }
                // a fresh lock of another process: put it back
                std::fs::rename(&aside, path).ok();
            }
        }
        match read_holder(path) {
            Some(h) => Err(Refused::Held(h)),
            None => Err(Refused::Io(std::io::Error::other(format!("{} cannot be read as a lock", path.display())))),
        }
    }

    /// Take the lock at `path`, waiting up to `patience` while another process holds it.
    pub fn wait(path: &Path, patience: Duration) -> Result<Lock, Refused> {
        let start = Instant::now();
        loop {
            match Lock::take(path) {
                Err(Refused::Held(_)) if start.elapsed() < patience => {
                    std::thread::sleep(Duration::from_millis(100));
                }
                other => return other,
            }
        }
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        std::fs::remove_file(&self.path).ok();
    }
}

/// Take the lock at `path` for `what` (a run folder, a study's aggregate), waiting up to
/// `patience` while another process holds it; a stale one taken over is said on stderr.
/// The error: whether a live holder was the reason, and the message naming it.
pub fn acquire(path: &Path, what: &Path, patience: Duration) -> Result<Lock, (bool, String)> {
    match Lock::wait(path, patience) {
        Ok(l) => {
            if let Some(h) = &l.took_over {
                eprintln!("wetdem: {} was locked by {h}, which has ended: taken over", what.display());
            }
            Ok(l)
        }
        Err(Refused::Held(h)) => Err((true, held_message(what, path, &h))),
        Err(Refused::Io(e)) => Err((false, format!("error: cannot lock {}: {e}", path.display()))),
    }
}

/// The message for a folder another process holds, naming it and what to do.
pub fn held_message(what: &Path, lock: &Path, h: &Holder) -> String {
    let remedy = if h.host == host() {
        format!("wait for it, or stop it (kill -INT {}: it checkpoints)", h.pid)
    } else {
        format!("wait for it; if that process has ended, remove {}", lock.display())
    };
    format!("error: {} is being run by {h}: {remedy}", what.display())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_take_is_refused_until_the_first_lets_go() {
        let dir = std::env::temp_dir().join(format!("wetdem-lock-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(RUN_LOCK);
        let first = Lock::take(&path).unwrap();
        match Lock::take(&path) {
            Err(Refused::Held(h)) => assert_eq!((h.pid, h.host), (std::process::id(), host())),
            other => panic!("{other:?}"),
        }
        drop(first);
        assert!(!path.exists());
        assert!(Lock::take(&path).is_ok());
        std::fs::remove_dir_all(&dir).ok();
    }
}
