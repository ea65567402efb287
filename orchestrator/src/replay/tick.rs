//! The messages of one tick, by topic: what a replayed role reads its inputs from and what its
//! outputs are compared with.

use quadswarm::messages::{Command, PlantState, Reference, SharedData, Stamped};
use quadswarm::wiring::Topic;

use super::format::{Sent, unstamped};
use crate::frame::SwarmFrame;

/// The recorded messages of one tick (only the topics read, when replaying one role).
#[derive(Debug, Clone, Default)]
pub struct TickMessages {
    pub tick: u64,
    reference: Option<Reference>,
    /// Per UAV (index `i - 1`).
    states: Vec<Option<PlantState>>,
    shared: Vec<Option<SharedData>>,
    commands: Vec<Option<Command>>,
    telemetry: Vec<Option<quadswarm::messages::ControllerTelemetry>>,
}

impl TickMessages {
    pub fn new(uavs: usize) -> Self {
        Self {
            tick: 0,
            reference: None,
            states: vec![None; uavs],
            shared: vec![None; uavs],
            commands: vec![None; uavs],
            telemetry: vec![None; uavs],
        }
    }

    /// Empties it for tick `k`.
    pub fn reset(&mut self, k: u64) {
        self.tick = k;
        self.reference = None;
        self.states.iter_mut().for_each(|s| *s = None);
        self.shared.iter_mut().for_each(|s| *s = None);
        self.commands.iter_mut().for_each(|s| *s = None);
        self.telemetry.iter_mut().for_each(|s| *s = None);
    }

    /// Every message of a tick as the orchestrator gathered it, without the send-time stamps
    /// (wall clock): a replica keeps what it reads in its state (a link receiver's messages),
    /// and its keyframes are then the same bytes in every run.
    pub fn fill_from(&mut self, frame: &SwarmFrame) {
        self.reset(frame.tick);
        self.reference = Some(unstamped(*frame.reference));
        fn put<T: Copy + Stamped>(slots: &mut [Option<T>], xs: &[T]) {
            for (slot, x) in slots.iter_mut().zip(xs) {
                *slot = Some(unstamped(*x));
            }
        }
        put(&mut self.states, frame.states);
        put(&mut self.shared, frame.shared);
        put(&mut self.commands, frame.commands);
        put(&mut self.telemetry, frame.telemetry);
    }

    /// Keeps `m`; false if the tick already had a message on its topic, or its UAV is not in
    /// the swarm.
    pub fn insert(&mut self, m: Sent) -> bool {
        fn set<T>(slots: &mut [Option<T>], i: usize, m: T) -> bool {
            match slots.get_mut(i.wrapping_sub(1)) {
                Some(slot @ None) => {
                    *slot = Some(m);
                    true
                }
                _ => false,
            }
        }
        match m {
            Sent::Reference(r) => self.reference.replace(r).is_none(),
            Sent::State(s) => set(&mut self.states, s.uav as usize, s),
            Sent::Shared(s) => set(&mut self.shared, s.uav as usize, s),
            Sent::Command(c) => set(&mut self.commands, c.uav as usize, c),
            Sent::Telemetry(t) => set(&mut self.telemetry, t.uav as usize, t),
        }
    }

    /// The message of `topic`, if the tick has it.
    pub fn get(&self, topic: Topic) -> Option<Sent> {
        let at = |i: usize| i.wrapping_sub(1);
        match topic {
            Topic::Reference => self.reference.as_ref().map(Sent::reference),
            Topic::State(i) => self.states.get(at(i))?.as_ref().map(Sent::state),
            Topic::Shared(i) => self.shared.get(at(i))?.as_ref().map(Sent::shared),
            Topic::Command(i) => self.commands.get(at(i))?.as_ref().map(Sent::command),
            Topic::Telemetry(i) => self.telemetry.get(at(i))?.as_ref().map(Sent::telemetry),
            Topic::Control | Topic::Ready(_) | Topic::Traffic(_) => None,
        }
    }

    pub fn reference(&self) -> Option<&Reference> {
        self.reference.as_ref()
    }
    pub fn state(&self, i: usize) -> Option<&PlantState> {
        self.states.get(i.wrapping_sub(1))?.as_ref()
    }
    pub fn shared(&self, i: usize) -> Option<&SharedData> {
        self.shared.get(i.wrapping_sub(1))?.as_ref()
    }
    pub fn command(&self, i: usize) -> Option<&Command> {
        self.commands.get(i.wrapping_sub(1))?.as_ref()
    }
}
