//! quadswarm's iceoryx2 service variant: `ipc::Service` with a semaphore for the event
//! (wake-up) instead of a Unix datagram socket.
//!
//! A lockstep tick is a chain of wake-ups, and on this kind of machine a wake-up through the
//! default socket event costs about twice one through a process-shared semaphore (notes
//! §9.3-9.4: 5.1-5.8 against 2.6-2.8 us per round trip on one CPU, both with one event id;
//! about 8 system calls per hop against 1). iceoryx2 picks the event by the service type only,
//! so this is `ipc::Service` with one associated type changed.
//!
//! Two rules come with it, both kept by the endpoint: every process of a run uses this same
//! variant (a process of another variant opens the services without error and its wake-ups
//! never arrive), and nobody calls the semaphore's `timed_wait`, which polls (10 000
//! `sched_yield`s, then sleeps): finite waits go through the endpoint's timer instead
//! (endpoint.rs).

use core::fmt::Debug;

use iceoryx2::service::internal::ServiceInternal;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::{
    arc_sync_policy, bag, dynamic_storage, event, hash, monitoring, reactor,
    resizable_shared_memory, serialize, shared_memory, static_storage, zero_copy_connection,
};

/// `ipc::Service` of iceoryx2 0.10.0, its event a semaphore in shared memory.
#[derive(Debug, Clone)]
pub struct SemaphoreIpc {}

impl iceoryx2::service::Service for SemaphoreIpc {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    type Event = event::SemaphoreShmCountingBitSet;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl ServiceInternal<SemaphoreIpc> for SemaphoreIpc {}
