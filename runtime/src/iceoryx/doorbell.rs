//! One wake-up per group of inputs: a receiver's doorbell.
//!
//! Notifying a receiver's inbox after every message woke a sleeping agent for its state, again
//! for the reference, again for its traffic and again for its neighbours' shared data: about
//! 2.5 wake-ups a tick where its step needs two (BENCHMARKS.md, "One wake-up per group of
//! inputs"). A doorbell lets the receiver say what it sleeps for, a group of its inputs of one
//! tick (`Wiring::awaited`), and only the sender that completes the group notifies.
//!
//! The doorbell of a process is a small file in the run's root directory (on tmpfs, so it is
//! shared memory), mapped by the receiver and every sender that rings it:
//!
//! * word 0, `want`: the group and tick the receiver sleeps for, or 0;
//! * word `1 + slot`, one per awaited topic: one past the newest tick delivered on it. The
//!   sender writes it once the sample is in the queue, and the receiver as it takes a
//!   sample, so that a sample whose sender does not ring (a test probe) still counts.
//!
//! A sender stores its word, then reads `want`; the receiver stores `want`, then reads the
//! words; both sequentially consistent, so at least one of them sees the group complete. The
//! one that claims `want` back to 0 decides: a sender that claims it notifies, a receiver that
//! claims it does not sleep. So a wake-up is never lost and never doubled.

use std::fs::OpenOptions;
use std::io;
use std::ops::Range;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering::SeqCst};

use memmap2::MmapMut;

/// `want` when the receiver sleeps for nothing in particular.
const IDLE: u64 = 0;
const WORD: usize = std::mem::size_of::<AtomicU64>();

/// The `want` word of group `group` of tick `tick` (never [`IDLE`]).
fn wanted(tick: u64, group: usize) -> u64 {
    ((tick + 1) << 8) | (group as u64 & 0xff)
}

/// The tick and group of a `want` word other than [`IDLE`].
fn unwanted(want: u64) -> (u64, usize) {
    ((want >> 8) - 1, (want & 0xff) as usize)
}

/// One receiver's doorbell, as its receiver or one of its senders maps it.
pub struct Doorbell {
    map: MmapMut,
    /// The slots of each input group, consecutive.
    groups: Vec<Range<usize>>,
}

impl std::fmt::Debug for Doorbell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Doorbell")
            .field("groups", &self.groups)
            .finish_non_exhaustive()
    }
}

impl Doorbell {
    /// Maps (creating it if it is not there yet) the doorbell at `path` of a receiver whose
    /// groups have `sizes` slots each. Every process maps it with the same sizes (the run's
    /// wiring): the file is sized for them and starts zeroed.
    pub fn open(path: &Path, sizes: &[usize]) -> io::Result<Self> {
        let mut groups = Vec::with_capacity(sizes.len());
        let mut next = 0;
        for &n in sizes {
            groups.push(next..next + n);
            next += n;
        }
        let len = ((1 + next) * WORD) as u64;
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .open(path)?;
        if file.metadata()?.len() < len {
            file.set_len(len)?;
        }
        // SAFETY: the file belongs to this run, whose processes all map it with the same
        // layout and touch it only through the atomics below; it is never truncated.
        let map = unsafe { MmapMut::map_mut(&file)? };
        if map.len() < len as usize {
            return Err(io::Error::other(format!(
                "{} holds {} bytes, fewer than the {len} of its layout",
                path.display(),
                map.len()
            )));
        }
        Ok(Self { map, groups })
    }

    fn word(&self, i: usize) -> &AtomicU64 {
        let bytes = &self.map[i * WORD..(i + 1) * WORD];
        // SAFETY: the mapping is page-aligned, so every 8-byte word is aligned for an
        // `AtomicU64`; it lives as long as `self`, and other processes use it atomically only.
        unsafe { &*bytes.as_ptr().cast::<AtomicU64>() }
    }

    fn want(&self) -> &AtomicU64 {
        self.word(0)
    }

    fn arrived(&self, slot: usize) -> &AtomicU64 {
        self.word(1 + slot)
    }

    /// Whether every input of `group` of tick `tick` has been delivered.
    fn complete(&self, group: usize, tick: u64) -> bool {
        self.groups
            .get(group)
            .is_none_or(|slots| slots.clone().all(|s| self.arrived(s).load(SeqCst) > tick))
    }

    /// A sample of tick `tick` (one that covers every tick up to `tick`, as a grant does)
    /// was delivered on `slot`, of `group`: whether the receiver now needs a notification (the
    /// sample completed the group it sleeps for, and this sender claimed the wake-up).
    pub fn ring(&self, slot: usize, group: usize, tick: u64) -> bool {
        self.arrived(slot).fetch_max(tick + 1, SeqCst);
        let want = self.want().load(SeqCst);
        if want == IDLE {
            return false;
        }
        let (awaited, g) = unwanted(want);
        g == group
            && awaited <= tick
            && self.complete(group, awaited)
            && self
                .want()
                .compare_exchange(want, IDLE, SeqCst, SeqCst)
                .is_ok()
    }

    /// The receiver took a sample of tick `tick` from `slot`.
    pub fn took(&self, slot: usize, tick: u64) {
        self.arrived(slot).fetch_max(tick + 1, SeqCst);
    }

    /// The receiver is about to sleep until `group` of tick `tick` is complete: whether it
    /// should (false: the group is complete already, and no notification comes).
    pub fn expect(&self, tick: u64, group: usize) -> bool {
        let want = wanted(tick, group);
        self.want().store(want, SeqCst);
        if !self.complete(group, tick) {
            return true;
        }
        // Complete already: take the request back, unless a sender claimed it first, whose
        // notification is then on its way and ends the sleep at once.
        self.want()
            .compare_exchange(want, IDLE, SeqCst, SeqCst)
            .is_err()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bell(dir: &Path, sizes: &[usize]) -> Doorbell {
        Doorbell::open(&dir.join("bell-agent-1"), sizes).expect("map the doorbell")
    }

    fn tmp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("qs-bell-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("temp dir");
        d
    }

    #[test]
    fn only_the_sender_that_completes_the_awaited_group_notifies() {
        let dir = tmp("complete");
        // Group 0: state, reference; group 1: two neighbours.
        let receiver = bell(&dir, &[2, 2]);
        let sender = bell(&dir, &[2, 2]);
        assert!(receiver.expect(7, 1), "nothing has come: sleep");
        assert!(!sender.ring(2, 1, 7), "one neighbour of two");
        assert!(!sender.ring(0, 0, 8), "another group, another tick");
        assert!(sender.ring(3, 1, 7), "the last neighbour wakes it");
        assert!(!sender.ring(3, 1, 7), "and only once");
        // Now everything of group 1 of tick 7 is there: no sleep, no notification.
        assert!(!receiver.expect(7, 1));
        assert!(!sender.ring(2, 1, 7));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_sample_that_covers_later_ticks_completes_the_earlier_one() {
        let dir = tmp("grant");
        // Group 2: the grants, each allowing every tick below its limit.
        let receiver = bell(&dir, &[1, 0, 1]);
        let sender = bell(&dir, &[1, 0, 1]);
        assert!(receiver.expect(0, 2), "waits for the grant of tick 0");
        assert!(!sender.ring(0, 0, 5), "another group does not wake it");
        assert!(sender.ring(1, 2, 7), "a grant up to tick 7 does");
        assert!(!receiver.expect(6, 2), "tick 6 is granted already");
        assert!(receiver.expect(8, 2));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_sample_taken_without_a_ring_counts() {
        let dir = tmp("took");
        let receiver = bell(&dir, &[2]);
        let sender = bell(&dir, &[2]);
        // Slot 0's sender does not ring (a probe); the receiver took its sample.
        receiver.took(0, 3);
        assert!(receiver.expect(3, 0));
        assert!(sender.ring(1, 0, 3));
        // An empty group is always complete.
        let lonely = bell(&tmp("empty"), &[1, 0]);
        assert!(!lonely.expect(0, 1));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn racing_senders_and_a_receiver_never_lose_or_double_a_wake_up() {
        // Two senders deliver ticks 0..N on their slots, up to two ticks ahead of the
        // receiver, which waits for each tick: it sleeps (until a notification) or finds the
        // tick complete, and every sleep gets exactly one notification.
        use std::sync::Arc;
        let dir = tmp("race");
        let path = dir.join("bell-race");
        const N: u64 = 5_000;
        let notified = Arc::new(AtomicU64::new(0));
        let done = Arc::new(AtomicU64::new(0));
        let b = Doorbell::open(&path, &[2]).expect("map");
        let senders: Vec<_> = (0..2)
            .map(|slot| {
                let (path, notified, done) = (path.clone(), notified.clone(), done.clone());
                std::thread::spawn(move || {
                    let b = Doorbell::open(&path, &[2]).expect("map");
                    for k in 0..N {
                        // Three threads on two cores: yield, or the waiter starves its sender.
                        while done.load(SeqCst) + 2 <= k {
                            std::thread::yield_now();
                        }
                        if b.ring(slot, 0, k) {
                            notified.fetch_add(1, SeqCst);
                        }
                    }
                })
            })
            .collect();
        let mut slept = 0;
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
        for k in 0..N {
            if b.expect(k, 0) {
                slept += 1;
                while notified.load(SeqCst) < slept {
                    assert!(
                        std::time::Instant::now() < deadline,
                        "tick {k}: the wake-up of a sleep was lost"
                    );
                    std::thread::yield_now();
                }
            }
            assert!(b.complete(0, k), "woken before tick {k} was complete");
            done.store(k + 1, SeqCst);
        }
        for s in senders {
            s.join().expect("sender");
        }
        assert_eq!(notified.load(SeqCst), slept, "one notification per sleep");
        assert!(
            slept > 0,
            "the receiver never slept: the race was not exercised"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
