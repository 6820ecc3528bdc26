//! The iceoryx2 service variant the stack runs on: iceoryx2's `ipc::Service` with one
//! change, so that a sample loan does not touch the heap.
//!
//! iceoryx2 0.10 keeps the per-port and per-sample bookkeeping in its service's
//! `ArcThreadSafetyPolicy`; the stock single-threaded policy is an `Rc`, so every
//! `loan()` allocates one small block and every drop of a sample frees it. That is one
//! heap allocation per publish in every steady-state loop. [`Service`] swaps the policy
//! for [`PooledRc`], a single-threaded reference count whose blocks come from a recycling
//! pool of fixed-size free lists ([`block_pool`]): after the first few loans of a loop every
//! block is reused and the steady state allocates nothing.
//!
//! Every other building block (shared memory, connections, events, monitoring, storage)
//! is iceoryx2's recommended IPC choice, so the files in /dev/shm and /tmp/iceoryx2 have
//! the same layout as `ipc::Service` and a plain iceoryx2 program can talk to the stack.
//!
//! # Tied to iceoryx2 0.10.0
//!
//! This module implements iceoryx2 traits that are internal rather than a stable API:
//! `iceoryx2::service::Service` and `iceoryx2::service::internal::ServiceInternal`
//! (iceoryx2-0.10.0/src/service/mod.rs:940 and :659), `iceoryx2_cal::arc_sync_policy::
//! ArcSyncPolicy` and `LockGuard` (iceoryx2-cal-0.10.0/src/arc_sync_policy/mod.rs:120 and
//! :117), and `iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable`
//! (iceoryx2-bb-elementary-traits-0.10.0/src/testing/abandonable.rs:24). The root Cargo.toml
//! therefore pins every iceoryx2 crate to `=0.10.0`, and any iceoryx2 update must be reviewed
//! against this module. What [`PooledRc`] works around, in iceoryx2 0.10.0 (paths in the
//! crates' sources, e.g. under `~/.cargo/registry/src/*/`):
//!
//! * iceoryx2-0.10.0/src/service/ipc.rs:61-62: `ipc::Service`'s `ArcThreadSafetyPolicy` is
//!   `arc_sync_policy::single_threaded::SingleThreaded`;
//! * iceoryx2-cal-0.10.0/src/arc_sync_policy/single_threaded.rs:67-71: its `new` is
//!   `Rc::new`, one heap allocation (and one free when the last clone drops);
//! * iceoryx2-0.10.0/src/port/details/chunk_mut_shared_state.rs:98-116: every loaned chunk's
//!   `ChunkMutSharedState::new` calls `ArcThreadSafetyPolicy::new` (line 102), reached from
//!   `Publisher::loan_uninit` (src/port/publisher.rs:754-761) through `SampleMutUninit::new`
//!   (src/sample_mut_uninit.rs:322-329), and likewise for requests
//!   (src/request_mut_uninit.rs:155, :270) and responses (src/response_mut_uninit.rs:150,
//!   :256);
//! * iceoryx2-cal-0.10.0/src/arc_sync_policy/single_threaded.rs:48-58: the stock policy's
//!   `abandon_in_place`, whose behaviour [`PooledRc`]'s `Abandonable` impl reproduces.
//!
//! No upstream issue about the per-loan allocation was found; the closest is
//! eclipse-iceoryx/iceoryx2#101 ("Introduce `Rc` with custom allocator"), which asks for the
//! heap use of iceoryx2's `Rc` to go through a custom allocator.

use core::alloc::Layout;
use core::cell::Cell;
use core::fmt::Debug;
use core::marker::PhantomData;
use core::ops::Deref;
use core::ptr::NonNull;

use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_cal::arc_sync_policy::{ArcSyncPolicy, ArcSyncPolicyCreationError, LockGuard};
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::{
    bag, dynamic_storage, event, hash, monitoring, reactor, resizable_shared_memory, serialize,
    shared_memory, static_storage, zero_copy_connection,
};

/// iceoryx2's IPC service with a non-allocating thread-safety policy (see the module docs).
/// Ports of this service are, like those of `ipc::Service`, neither `Send` nor `Sync`.
#[derive(Debug, Clone)]
pub struct Service {}

impl iceoryx2::service::Service for Service {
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
    type Event = event::recommended::Ipc;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> = PooledRc<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<Service> for Service {}

struct Inner<T> {
    refs: Cell<usize>,
    value: T,
}

/// A single-threaded reference-counted box whose memory comes from [`block_pool`].
pub struct PooledRc<T: Send + Debug + Abandonable> {
    ptr: NonNull<Inner<T>>,
    _owns: PhantomData<Inner<T>>,
}

impl<T: Send + Debug + Abandonable> PooledRc<T> {
    fn inner(&self) -> &Inner<T> {
        // SAFETY: `ptr` points to a live, initialised `Inner<T>` while any handle exists.
        unsafe { self.ptr.as_ref() }
    }

    /// # Safety
    /// The caller must be the last handle and must not use `ptr` afterwards.
    unsafe fn release(ptr: NonNull<Inner<T>>, drop_value: bool) {
        if drop_value {
            // SAFETY: the last handle owns the value.
            unsafe { core::ptr::drop_in_place(ptr.as_ptr()) };
        }
        // SAFETY: the block came from `block_pool::take` with this layout.
        unsafe { block_pool::give(ptr.cast(), Layout::new::<Inner<T>>()) };
    }
}

impl<T: Send + Debug + Abandonable> Debug for PooledRc<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PooledRc")
            .field("refs", &self.inner().refs.get())
            .field("value", &self.inner().value)
            .finish()
    }
}

impl<T: Send + Debug + Abandonable> Clone for PooledRc<T> {
    fn clone(&self) -> Self {
        let refs = &self.inner().refs;
        refs.set(refs.get() + 1);
        Self {
            ptr: self.ptr,
            _owns: PhantomData,
        }
    }
}

impl<T: Send + Debug + Abandonable> Drop for PooledRc<T> {
    fn drop(&mut self) {
        let refs = &self.inner().refs;
        let left = refs.get() - 1;
        refs.set(left);
        if left == 0 {
            // SAFETY: this was the last handle.
            unsafe { Self::release(self.ptr, true) };
        }
    }
}

impl<T: Send + Debug + Abandonable> Abandonable for PooledRc<T> {
    unsafe fn abandon_in_place(this: NonNull<Self>) {
        // SAFETY: the caller hands over `this`; it is not dropped afterwards.
        let ptr = unsafe { this.as_ref() }.ptr;
        // SAFETY: `ptr` is live while `this` exists.
        let inner = unsafe { ptr.as_ref() };
        if inner.refs.get() == 1 {
            // SAFETY: the last handle abandons the value instead of dropping it, as the
            // stock policy does, then returns the block.
            unsafe {
                T::abandon_in_place(NonNull::new_unchecked(&inner.value as *const T as *mut T));
                Self::release(ptr, false);
            }
        } else {
            inner.refs.set(inner.refs.get() - 1);
        }
    }
}

/// Access to the value of a [`PooledRc`].
pub struct Guard<'parent, T> {
    value: &'parent T,
}

impl<T> Deref for Guard<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.value
    }
}

impl<'parent, T: Send + Debug + Abandonable> LockGuard<'parent, T> for Guard<'parent, T> {}

impl<T: Send + Debug + Abandonable> ArcSyncPolicy<T> for PooledRc<T> {
    type LockGuard<'parent>
        = Guard<'parent, T>
    where
        Self: 'parent,
        T: 'parent;

    fn new(value: T) -> Result<Self, ArcSyncPolicyCreationError> {
        let block = block_pool::take(Layout::new::<Inner<T>>())
            .ok_or(ArcSyncPolicyCreationError::InsufficientResources)?;
        let ptr = block.cast::<Inner<T>>();
        // SAFETY: the block is fresh, sized and aligned for `Inner<T>`.
        unsafe {
            ptr.as_ptr().write(Inner {
                refs: Cell::new(1),
                value,
            })
        };
        Ok(Self {
            ptr,
            _owns: PhantomData,
        })
    }

    fn lock(&self) -> Guard<'_, T> {
        Guard {
            value: &self.inner().value,
        }
    }
}

/// Free lists of fixed-size blocks, one per layout (up to [`block_pool::CLASSES`]
/// layouts; others go straight to the global allocator), filled [`block_pool::BATCH`] at a
/// time. A freed block is kept on its list and handed out again, so heap allocations happen
/// only when more than a batch of blocks of one layout are live at once, not per loan. Shared by all threads behind one
/// uncontended mutex (ports are single-threaded, but a process may run ports on several
/// threads).
pub mod block_pool {
    use core::alloc::Layout;
    use core::ptr::NonNull;
    use std::sync::Mutex;

    /// Number of distinct block layouts pooled.
    pub const CLASSES: usize = 32;

    #[derive(Clone, Copy)]
    struct Class {
        layout: Option<Layout>,
        head: *mut u8,
        free: usize,
    }

    struct Pool([Class; CLASSES]);

    // SAFETY: the raw pointers are free blocks owned by the pool, only touched under the lock.
    unsafe impl Send for Pool {}

    static POOL: Mutex<Pool> = Mutex::new(Pool(
        [Class {
            layout: None,
            head: core::ptr::null_mut(),
            free: 0,
        }; CLASSES],
    ));

    fn poolable(layout: Layout) -> bool {
        layout.size() >= size_of::<*mut u8>() && layout.align() >= align_of::<*mut u8>()
    }

    /// Blocks allocated at once when a layout's free list is empty: one is handed out, the
    /// others wait on the list. The first loan of a layout happens while a process warms up,
    /// so up to this many loans live at once (on any of its threads) never allocate later,
    /// even if warm-up never had two at the same time.
    pub const BATCH: usize = 16;

    /// A block for `layout`, reused if one is free. `None` only if the allocator fails.
    pub fn take(layout: Layout) -> Option<NonNull<u8>> {
        if !poolable(layout) {
            // SAFETY: layouts of `Inner<T>` have a non-zero size.
            return NonNull::new(unsafe { std::alloc::alloc(layout) });
        }
        let mut pool = POOL.lock().unwrap_or_else(|p| p.into_inner());
        let class = match pool.0.iter().position(|c| c.layout == Some(layout)) {
            Some(i) => Some(i),
            None => pool.0.iter().position(|c| c.layout.is_none()),
        };
        let Some(class) = class.map(|i| &mut pool.0[i]) else {
            // SAFETY: as above.
            return NonNull::new(unsafe { std::alloc::alloc(layout) });
        };
        class.layout = Some(layout);
        if class.head.is_null() {
            for _ in 0..BATCH {
                // SAFETY: as above.
                let Some(block) = NonNull::new(unsafe { std::alloc::alloc(layout) }) else {
                    break;
                };
                // SAFETY: the block is at least one pointer large and aligned for one.
                unsafe { block.cast::<*mut u8>().as_ptr().write(class.head) };
                class.head = block.as_ptr();
                class.free += 1;
            }
        }
        let block = NonNull::new(class.head)?;
        // SAFETY: a free block stores the next free block in its first word.
        class.head = unsafe { block.cast::<*mut u8>().as_ptr().read() };
        class.free -= 1;
        Some(block)
    }

    /// Returns a block taken with `layout`.
    ///
    /// # Safety
    /// `block` came from [`take`] with the same `layout` and is no longer used.
    pub unsafe fn give(block: NonNull<u8>, layout: Layout) {
        if poolable(layout) {
            let mut pool = POOL.lock().unwrap_or_else(|p| p.into_inner());
            let slot = match pool.0.iter().position(|c| c.layout == Some(layout)) {
                Some(i) => Some(i),
                None => pool.0.iter().position(|c| c.layout.is_none()),
            };
            if let Some(i) = slot {
                let class = &mut pool.0[i];
                class.layout = Some(layout);
                // SAFETY: the block is at least one pointer large and aligned for one.
                unsafe { block.cast::<*mut u8>().as_ptr().write(class.head) };
                class.head = block.as_ptr();
                class.free += 1;
                return;
            }
        }
        // SAFETY: allocated by the global allocator with `layout`.
        unsafe { std::alloc::dealloc(block.as_ptr(), layout) };
    }

    /// Free blocks held for `layout` (for tests).
    pub fn free_blocks(layout: Layout) -> usize {
        let pool = POOL.lock().unwrap_or_else(|p| p.into_inner());
        pool.0
            .iter()
            .find(|c| c.layout == Some(layout))
            .map_or(0, |c| c.free)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::rc::Rc;

    #[derive(Debug)]
    struct Probe {
        drops: Rc<Cell<u32>>,
        abandons: Rc<Cell<u32>>,
        _pad: [u64; 3],
    }

    // SAFETY (test only): probes never cross threads.
    unsafe impl Send for Probe {}

    impl Drop for Probe {
        fn drop(&mut self) {
            self.drops.set(self.drops.get() + 1);
        }
    }

    impl Abandonable for Probe {
        unsafe fn abandon_in_place(this: NonNull<Self>) {
            let this = unsafe { this.as_ref() };
            this.abandons.set(this.abandons.get() + 1);
        }
    }

    fn probe() -> (Probe, Rc<Cell<u32>>, Rc<Cell<u32>>) {
        let drops = Rc::new(Cell::new(0));
        let abandons = Rc::new(Cell::new(0));
        let p = Probe {
            drops: drops.clone(),
            abandons: abandons.clone(),
            _pad: [0; 3],
        };
        (p, drops, abandons)
    }

    #[test]
    fn value_is_dropped_once_with_the_last_handle() {
        let (p, drops, _) = probe();
        let a = PooledRc::new(p).unwrap();
        let b = a.clone();
        assert!(core::ptr::eq(&*a.lock(), &*b.lock()));
        drop(a);
        assert_eq!(drops.get(), 0);
        drop(b);
        assert_eq!(drops.get(), 1);
    }

    #[test]
    fn blocks_are_reused() {
        let layout = Layout::new::<Inner<Probe>>();
        let (p, _, _) = probe();
        let first = PooledRc::new(p).unwrap();
        let addr = first.ptr.as_ptr() as usize;
        drop(first);
        assert!(block_pool::free_blocks(layout) >= 1);
        // The most recently freed block is handed out next (tests in this module run in
        // parallel, so another test may take it first; retry a few times).
        let reused = (0..8).any(|_| {
            let (p, _, _) = probe();
            let again = PooledRc::new(p).unwrap();
            again.ptr.as_ptr() as usize == addr
        });
        assert!(reused);
    }

    #[test]
    fn abandoning_the_last_handle_abandons_the_value_without_dropping_it() {
        let (p, drops, abandons) = probe();
        let a = core::mem::ManuallyDrop::new(PooledRc::new(p).unwrap());
        unsafe { PooledRc::abandon_in_place(NonNull::from(&*a)) };
        assert_eq!((drops.get(), abandons.get()), (0, 1));
    }

    #[test]
    fn abandoning_a_shared_handle_only_releases_it() {
        let (p, drops, abandons) = probe();
        let a = PooledRc::new(p).unwrap();
        let b = core::mem::ManuallyDrop::new(a.clone());
        unsafe { PooledRc::abandon_in_place(NonNull::from(&*b)) };
        assert_eq!(a.inner().refs.get(), 1);
        drop(a);
        assert_eq!((drops.get(), abandons.get()), (1, 0));
    }
}
