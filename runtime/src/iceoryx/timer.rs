//! Finite waits without the semaphore's `timed_wait`, which polls (service.rs): a thread of
//! the endpoint's process notifies the endpoint's own inbox, with its own event id, once the
//! deadline of the current wait has passed. The wait itself stays a `blocking_wait`.
//!
//! A wait only stores its deadline (an atomic store, no system call). The timer sleeps until
//! the deadline it last saw and, if a later wait has moved it on, sleeps again, so a process
//! that waits with a 20 ms slice and is woken every tick wakes the timer about every 20 ms. It
//! is started with the first finite wait: the role processes, which wait for ever, have none.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::prelude::{EventId, NodeBuilder, SignalHandlingMode};

use super::Svc;

/// The event id of the timer's notifications; the data's are 0.
pub(super) const TIMER_EVENT: EventId = EventId::new(1);

/// Idle timers look for a new deadline this often at the latest (a wait that arms an idle
/// timer also wakes it at once).
const IDLE: Duration = Duration::from_millis(100);

/// The timer of one endpoint.
pub(super) struct Timer {
    /// Nanoseconds since `epoch` of the current deadline; 0: none.
    deadline: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    epoch: Instant,
    thread: Option<JoinHandle<()>>,
}

impl Timer {
    /// Starts the timer thread of the process whose inbox `open` opens a notifier on (called
    /// in the timer's thread: iceoryx2 ports belong to one thread).
    pub(super) fn start<F: FnMut()>(
        name: String,
        open: impl FnOnce(&iceoryx2::node::Node<Svc>) -> Option<F> + Send + 'static,
        config: iceoryx2::config::Config,
    ) -> std::io::Result<Self> {
        let deadline = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let epoch = Instant::now();
        let (d, s) = (Arc::clone(&deadline), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name(format!("{name} timer"))
            .spawn(move || {
                let node = NodeBuilder::new()
                    .config(&config)
                    .signal_handling_mode(SignalHandlingMode::Disabled)
                    .create::<Svc>();
                let Some(mut notify) = node.ok().as_ref().and_then(open) else {
                    tracing::warn!("{name}: the wait timer could not open the inbox");
                    return;
                };
                run(&d, &s, epoch, |_| notify());
            })?;
        Ok(Self {
            deadline,
            stop,
            epoch,
            thread: Some(thread),
        })
    }

    /// Arms the timer for `timeout` from now, replacing any earlier deadline.
    pub(super) fn arm(&self, timeout: Duration) {
        let at = (self.epoch.elapsed() + timeout).as_nanos().max(1) as u64;
        if self.deadline.swap(at, Ordering::AcqRel) == 0
            && let Some(t) = &self.thread
        {
            t.thread().unpark();
        }
    }
}

fn run(deadline: &AtomicU64, stop: &AtomicBool, epoch: Instant, mut fire: impl FnMut(u64)) {
    while !stop.load(Ordering::Acquire) {
        let d = deadline.load(Ordering::Acquire);
        if d == 0 {
            std::thread::park_timeout(IDLE);
            continue;
        }
        let now = epoch.elapsed().as_nanos() as u64;
        if now >= d {
            if deadline
                .compare_exchange(d, 0, Ordering::AcqRel, Ordering::Acquire)
                .is_ok()
            {
                fire(d);
            }
        } else {
            std::thread::park_timeout(Duration::from_nanos(d - now));
        }
    }
}

impl Drop for Timer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}
