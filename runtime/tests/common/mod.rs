//! Helpers the runtime's integration tests share.
#![allow(dead_code)] // each test binary uses its own subset

use quadswarm_runtime::iceoryx::RunNamespace;

/// A test's own namespace (`<pid>-<tag>`): cleaned up when created (leftovers of an earlier
/// process with the same pid) and when dropped, also while unwinding from a failed assertion.
pub struct NsGuard(pub RunNamespace);

impl NsGuard {
    pub fn new(tag: &str) -> Self {
        let ns = RunNamespace::new(format!("{}-{tag}", std::process::id())).expect("run id");
        ns.cleanup().expect("initial cleanup");
        NsGuard(ns)
    }
}

impl std::ops::Deref for NsGuard {
    type Target = RunNamespace;
    fn deref(&self) -> &RunNamespace {
        &self.0
    }
}

impl Drop for NsGuard {
    fn drop(&mut self) {
        if let Err(e) = self.0.cleanup() {
            eprintln!("cleanup of {} failed: {e}", self.0.run_id());
        }
    }
}
