//! Run isolation: one [`RunNamespace`] per simulation run.
//!
//! iceoryx2 puts every resource of a run in two places:
//! * `/dev/shm/<prefix>*`: POSIX shared memory (data segments, queues, event bitsets, ...).
//!   Shared memory names cannot contain a directory, hence the file-name prefix;
//! * `<root>/`: Unix sockets of the event listeners, static service files, node files.
//!
//! Two runs with different run ids never see each other, even with identical service names.
//! iceoryx2 does not remove everything on a clean exit (a `…global_mgmt` file per prefix stays
//! in `/dev/shm`, and empty directories stay under the root), and nothing at all after a
//! crash, so whoever owns the run calls [`RunNamespace::cleanup`] when it ends.
//!
//! The owner of a run (the orchestrator) holds [`RunOwner`]: an exclusive `flock` on
//! `<root>/owner.lock`, which the kernel releases when the owner dies however it dies. A run
//! whose lock nobody holds is stale, and [`RunNamespace::cleanup_stale`] removes it; a run
//! whose owner is alive is never touched.

use std::io;
use std::path::{Path as StdPath, PathBuf};
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::prelude::{CallbackProgression, FileName, Node, NodeState};
use iceoryx2::prelude::{Path as IoxPath, SemanticString};

use crate::error::{Result, TransportError};

/// Directory under which every run has its root directory: iceoryx2's static service files,
/// node files and locks. On tmpfs beside the segments: on a disk's file system (ext4 here)
/// creating and deleting the thousands of files of a large swarm was most of its start-up
/// (a ring of 256 UAVs started in 13.6 s with the root under /tmp, 5.9 s on tmpfs).
pub const ROOT_BASE: &str = "/dev/shm/quadswarm";
/// Where Linux keeps POSIX shared memory.
const SHM_DIR: &str = "/dev/shm";
/// How iceoryx2 0.10 ends the name of a prefix's management segment (its node counter).
const GLOBAL_MGMT_SUFFIX: &str = ".global_mgmt";
/// The lock file of a run's owner, in its root directory.
const OWNER_LOCK: &str = "owner.lock";
/// A run with no owner lock (made by something other than the orchestrator) counts as stale
/// only when its root directory is this old and it has no live node: it may be starting up.
const UNOWNED_MIN_AGE: Duration = Duration::from_secs(60);

/// Longest accepted run id. The longest path iceoryx2 builds is a listener socket,
/// `<root><prefix><listener id: up to 39 digits>.event`, i.e. `64 + 2 * len(run_id)` bytes
/// with our root and prefix, and a Unix socket path must fit in 108 bytes.
pub const MAX_RUN_ID_LEN: usize = 20;

/// The namespace of one run: root path `/dev/shm/quadswarm/<run_id>/` and file prefix
/// `qs<run_id>_`.
///
/// A run id is 1 to [`MAX_RUN_ID_LEN`] characters from `[A-Za-z0-9-]`. `_` is not allowed:
/// it ends the prefix, so run `a` (prefix `qsa_`) could otherwise match the files of run
/// `a_b` (prefix `qsa_b_`) in [`RunNamespace::cleanup`].
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunNamespace {
    run_id: String,
}

/// What [`RunNamespace::cleanup`] removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanupReport {
    /// Files `/dev/shm/<prefix>*` removed.
    pub shm_files: usize,
    /// Files (not directories) removed under the root directory.
    pub root_files: usize,
    /// Whether the root directory existed and was removed.
    pub root_removed: bool,
}

impl CleanupReport {
    /// Total number of files removed.
    pub fn files(&self) -> usize {
        self.shm_files + self.root_files
    }
}

/// Why `run_id` is not one (1 to [`MAX_RUN_ID_LEN`] characters from `[A-Za-z0-9-]`).
pub fn check_run_id(run_id: &str) -> std::result::Result<(), String> {
    if run_id.is_empty() || run_id.len() > MAX_RUN_ID_LEN {
        return Err(format!(
            "must be 1 to {MAX_RUN_ID_LEN} characters long ({} here)",
            run_id.chars().count()
        ));
    }
    match run_id
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '-'))
    {
        Some(c) => Err(format!("character {c:?} is not in [A-Za-z0-9-]")),
        None => Ok(()),
    }
}

impl RunNamespace {
    /// Validates `run_id` and builds the namespace. Nothing is created on disk.
    pub fn new(run_id: impl Into<String>) -> Result<Self> {
        let run_id = run_id.into();
        let invalid = |reason: String| TransportError::InvalidRunId {
            run_id: run_id.clone(),
            reason,
        };
        check_run_id(&run_id).map_err(invalid)?;
        let ns = Self {
            run_id: run_id.clone(),
        };
        ns.try_iceoryx_config().map_err(invalid)?;
        Ok(ns)
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// `/dev/shm/quadswarm/<run_id>/` (with the trailing slash iceoryx2 wants).
    pub fn root_path(&self) -> PathBuf {
        PathBuf::from(format!("{ROOT_BASE}/{}/", self.run_id))
    }

    /// `qs<run_id>_`, the prefix of every file of this run.
    pub fn prefix(&self) -> String {
        format!("qs{}_", self.run_id)
    }

    fn try_iceoryx_config(&self) -> std::result::Result<Config, String> {
        // `Config::default()`, not `Config::global_config()`: the latter reads config files
        // relative to the current directory and the home directory.
        let mut cfg = Config::default();
        cfg.global.prefix = FileName::new(self.prefix().as_bytes())
            .map_err(|e| format!("prefix not accepted by iceoryx2: {e:?}"))?;
        let root = self.root_path();
        let root = IoxPath::new(root.to_string_lossy().as_bytes())
            .map_err(|e| format!("root path not accepted by iceoryx2: {e:?}"))?;
        cfg.global.set_root_path(&root);
        // No look for dead processes at every node and service: each opens the files of every
        // node of the run, O(N^2) at the start of a swarm. A process restarted after kill -9
        // still takes its dead predecessor's ports: the endpoint looks once, when a port
        // cannot be had (`endpoint::after_dead_processes`); the orchestrator removes the
        // whole namespace at the end of the run.
        cfg.global.node.cleanup_dead_nodes_on_creation = false;
        cfg.global.node.cleanup_dead_nodes_on_destruction = false;
        cfg.global.service.cleanup_dead_nodes_on_open = false;
        Ok(cfg)
    }

    /// The iceoryx2 configuration of this run, built in code from `Config::default()` with
    /// this namespace's prefix and root path.
    pub(crate) fn iceoryx_config(&self) -> Config {
        self.try_iceoryx_config()
            .expect("validated in RunNamespace::new")
    }

    /// Removes every `/dev/shm/<prefix>*` file and the root directory. Call it only when no
    /// process of the run is alive any more (iceoryx2's maintainers warn that deleting the
    /// files of live processes breaks them). Files that disappear concurrently are ignored.
    pub fn cleanup(&self) -> io::Result<CleanupReport> {
        let mut report = CleanupReport::default();
        for path in self.shm_files()? {
            match std::fs::remove_file(&path) {
                Ok(()) => report.shm_files += 1,
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(with_path(e, &path)),
            }
        }
        let root = self.root_path();
        if root.exists() {
            let mut entries = Vec::new();
            walk(&root, &mut entries)?;
            report.root_files = entries.iter().filter(|p| !p.is_dir()).count();
            match std::fs::remove_dir_all(&root) {
                Ok(()) => report.root_removed = true,
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(with_path(e, &root)),
            }
        }
        Ok(report)
    }

    /// Everything of this run still on disk: `/dev/shm/<prefix>*` files, the root directory
    /// and everything below it. Empty after a successful [`cleanup`](Self::cleanup).
    pub fn leftovers(&self) -> Vec<PathBuf> {
        let mut out = self.shm_files().unwrap_or_default();
        let root = self.root_path();
        if root.exists() {
            out.push(root.clone());
            let _ = walk(&root, &mut out);
        }
        out
    }

    /// Whether any node of this run belongs to a live process (iceoryx2 detects dead nodes
    /// through a file lock the kernel drops when a process dies).
    pub fn is_alive(&self) -> Result<bool> {
        if !self.root_path().exists() {
            return Ok(false);
        }
        let mut alive = false;
        Node::<super::Svc>::list(&self.iceoryx_config(), |state| {
            if matches!(state, NodeState::Alive(_)) {
                alive = true;
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        })
        .map_err(|e| TransportError::Node {
            process: "<namespace>".into(),
            run_id: self.run_id.clone(),
            source: Box::new(e),
        })?;
        Ok(alive)
    }

    /// The namespaces that have a root directory under [`ROOT_BASE`].
    pub fn list_runs() -> io::Result<Vec<RunNamespace>> {
        let dir = match std::fs::read_dir(ROOT_BASE) {
            Ok(d) => d,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(e),
        };
        let mut runs = Vec::new();
        for entry in dir {
            let entry = entry?;
            if let Some(name) = entry.file_name().to_str()
                && let Ok(ns) = RunNamespace::new(name)
            {
                runs.push(ns);
            }
        }
        runs.sort_by(|a, b| a.run_id.cmp(&b.run_id));
        Ok(runs)
    }

    /// Creates the root directory and takes the owner lock: call it before any process of
    /// the run creates a node, and keep the guard until every process of the run has exited.
    pub fn claim(&self) -> io::Result<RunOwner> {
        use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
        let root = self.root_path();
        std::fs::create_dir_all(&root).map_err(|e| with_path(e, &root))?;
        // Owner-only, like the run's shared memory (iceoryx2 makes its segments 0600): no
        // other user lists the run's sockets and service files.
        std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o700))
            .map_err(|e| with_path(e, &root))?;
        let path = root.join(OWNER_LOCK);
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .mode(0o600)
            .open(&path)
            .map_err(|e| with_path(e, &path))?;
        file.try_lock().map_err(|e| {
            io::Error::new(
                io::ErrorKind::AlreadyExists,
                format!(
                    "{}: run {} has an owner already ({e})",
                    path.display(),
                    self.run_id
                ),
            )
        })?;
        Ok(RunOwner { _file: file })
    }

    /// Whether this run is stale: its owner died (nobody holds the owner lock) or, for a run
    /// without an owner lock, its root directory is older than a minute and no node of it is
    /// alive. A run that is being claimed right now looks owned or young, never stale.
    pub fn is_stale(&self) -> bool {
        let root = self.root_path();
        match std::fs::File::open(root.join(OWNER_LOCK)) {
            // The lock is shared by nobody else's open file: try_lock succeeds only if the
            // owner's descriptor is gone. Dropping `f` releases our probe lock at once.
            Ok(f) => f.try_lock().is_ok(),
            Err(_) => {
                let age = std::fs::metadata(&root)
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| t.elapsed().ok());
                age.is_some_and(|a| a >= UNOWNED_MIN_AGE) && !self.is_alive().unwrap_or(true)
            }
        }
    }

    /// Removes every stale run (see [`is_stale`](Self::is_stale)) under [`ROOT_BASE`], and the
    /// `/dev/shm` files of runs whose root directory is gone (a run creates its root before
    /// any shared memory, so such files belong to no live run). Returns what was removed.
    pub fn cleanup_stale() -> io::Result<Vec<(RunNamespace, CleanupReport)>> {
        let mut removed = Vec::new();
        for ns in Self::list_runs()? {
            if ns.is_stale() {
                let report = ns.cleanup()?;
                removed.push((ns, report));
            }
        }
        for ns in orphaned_shm_runs()? {
            // Re-check: a run may have claimed its root since the listing.
            if !ns.root_path().exists() {
                let report = ns.cleanup()?;
                removed.push((ns, report));
            }
        }
        Ok(removed)
    }

    /// Makes the run's shared memory owner-only (0600) where iceoryx2 does not: it makes its
    /// segments 0600 except one: the management segment of a prefix (`*.global_mgmt`, a node
    /// counter), which it opens to every user (0666) so that processes of any user can share
    /// a prefix. A run's processes are all one user's, so it is closed here, by each process
    /// as soon as its node exists (the first node creates it). Returns how many it changed.
    pub fn restrict_shared_memory(&self) -> io::Result<usize> {
        use std::os::unix::fs::PermissionsExt;
        let mut changed = 0;
        // Only the management segment is looked at, by its name: the others are 0600 already,
        // and a large swarm has thousands of them for every process to stat (or to sort) at
        // its start.
        let prefix = self.prefix();
        for entry in std::fs::read_dir(SHM_DIR)? {
            let entry = entry?;
            let name = entry.file_name();
            let Some(name) = name.to_str() else { continue };
            if !(name.starts_with(&prefix) && name.ends_with(GLOBAL_MGMT_SUFFIX)) {
                continue;
            }
            let path = entry.path();
            let Ok(meta) = std::fs::metadata(&path) else {
                continue; // removed meanwhile
            };
            if meta.permissions().mode() & 0o077 != 0 {
                std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600))
                    .map_err(|e| with_path(e, &path))?;
                changed += 1;
            }
        }
        Ok(changed)
    }

    fn shm_files(&self) -> io::Result<Vec<PathBuf>> {
        let prefix = self.prefix();
        let mut out = Vec::new();
        for entry in std::fs::read_dir(SHM_DIR)? {
            let entry = entry?;
            if entry
                .file_name()
                .to_str()
                .is_some_and(|n| n.starts_with(&prefix))
            {
                out.push(entry.path());
            }
        }
        out.sort();
        Ok(out)
    }
}

/// The owner's hold on a run (see [`RunNamespace::claim`]); dropping it releases the lock.
#[derive(Debug)]
pub struct RunOwner {
    _file: std::fs::File,
}

/// Runs that have `/dev/shm/qs<run id>_*` files but no root directory.
fn orphaned_shm_runs() -> io::Result<Vec<RunNamespace>> {
    let mut runs: Vec<RunNamespace> = Vec::new();
    for entry in std::fs::read_dir(SHM_DIR)? {
        let name = entry?.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix("qs")) else {
            continue;
        };
        let Some((id, _)) = rest.split_once('_') else {
            continue;
        };
        if let Ok(ns) = RunNamespace::new(id)
            && !ns.root_path().exists()
            && !runs.contains(&ns)
        {
            runs.push(ns);
        }
    }
    Ok(runs)
}

fn walk(dir: &StdPath, out: &mut Vec<PathBuf>) -> io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let path = entry.path();
        let is_dir = entry.file_type()?.is_dir();
        out.push(path.clone());
        if is_dir {
            walk(&path, out)?;
        }
    }
    Ok(())
}

fn with_path(e: io::Error, path: &StdPath) -> io::Error {
    io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}
