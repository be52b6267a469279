//! The engine-facing half: [`ShmSink`] turns engine updates into outbox
//! entries and wakes the shared-memory thread, without ever blocking.

use crate::stats::{Counters, add};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::ipc_threadsafe;
use orient_engine::{AttitudeView, Sink, Update};
use parking_lot::Mutex;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};

/// What the thread publishes for one update: the engine's [`Update`] without
/// the id (owned, so it can wait in the outbox).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pending {
    pub shm_key: u64,
    /// The engine's change number (0: not from an update, e.g. at start).
    pub change: u64,
    pub view: AttitudeView,
}

/// One outbox entry, in engine order. (An update is a few hundred bytes, kept
/// by value: boxing it would allocate on the ingest path.)
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Event {
    Update(Pending),
    /// The stream was deleted: drop its attitude service.
    Removed(u64),
}

impl Event {
    fn key(&self) -> u64 {
        match self {
            Event::Update(p) => p.shm_key,
            Event::Removed(k) => *k,
        }
    }
}

/// Updates waiting for the thread. While `queue` has room every update is
/// kept (subscribers see every update); once it is full, later events go to
/// `overflow`, one per stream (the newest wins). Every `overflow` entry is
/// newer than every `queue` entry of its stream, because the queue stays full
/// until the thread takes both at once — so draining the queue, then the
/// overflow, keeps each stream's order and always ends on its latest state.
#[derive(Debug, Default)]
pub(crate) struct Outbox {
    pub queue: VecDeque<Event>,
    pub overflow: HashMap<u64, Event>,
}

thread_local! {
    /// On an adapter's shared-memory thread: the address of that adapter's
    /// [`Shared`] (set once when the thread starts); 0 elsewhere.
    pub(crate) static ON_SHM_THREAD: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// State shared by the sink, the thread and the handle.
pub(crate) struct Shared {
    pub outbox: Mutex<Outbox>,
    pub capacity: usize,
    /// True from the first event after the thread last drained until it drains
    /// again: only the event that sets it pays for a notification.
    pub wake_armed: AtomicBool,
    /// Wakes the thread (private event service; ipc_threadsafe: Send + Sync).
    pub wake: Notifier<ipc_threadsafe::Service>,
    /// Set by shutdown; the thread exits at its next wake.
    pub stop: AtomicBool,
    pub counters: std::sync::Arc<Counters>,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared")
            .field("capacity", &self.capacity)
            .field("stop", &self.stop)
            .finish_non_exhaustive()
    }
}

impl Shared {
    pub fn push(&self, ev: Event) {
        let on_thread =
            ON_SHM_THREAD.with(std::cell::Cell::get) == std::ptr::from_ref(self) as usize;
        {
            let mut o = self.outbox.lock();
            if o.overflow.is_empty() && o.queue.len() < self.capacity {
                o.queue.push_back(ev);
            } else {
                let older = match (o.overflow.get(&ev.key()), &ev) {
                    // An update that lost a race to a newer one stays out.
                    (Some(Event::Update(kept)), Event::Update(new)) => new.change < kept.change,
                    _ => false,
                };
                if older || o.overflow.insert(ev.key(), ev).is_some() {
                    add(&self.counters.attitudes_coalesced, 1);
                }
            }
        }
        // The shared-memory thread flushes the outbox after every batch it
        // applies: waking itself would only cost a syscall and a spurious pass.
        if !on_thread {
            self.wake();
        }
    }

    /// Wakes the thread unless a wake is already on its way (non-blocking: a
    /// datagram `try_send`; a full socket means a wake is pending anyway).
    pub fn wake(&self) {
        if !self.wake_armed.swap(true, Ordering::AcqRel) {
            let _ = self.wake.notify();
        }
    }

    /// Takes everything queued, into `into` (which must be empty), re-arming the wake.
    pub fn take(&self, into: &mut Outbox) {
        self.wake_armed.store(false, Ordering::Release);
        let mut o = self.outbox.lock();
        std::mem::swap(&mut *o, into);
    }
}

/// The engine sink of the shared-memory adapter (from [`crate::prepare`]).
/// `on_update` copies the update into the outbox and returns; it never
/// blocks on I/O.
#[derive(Debug)]
pub struct ShmSink {
    pub(crate) shared: std::sync::Arc<Shared>,
}

impl Sink for ShmSink {
    fn on_update(&self, u: &Update<'_>) {
        self.shared.push(Event::Update(Pending {
            shm_key: u.shm_key,
            change: u.change,
            view: u.view,
        }));
    }

    fn on_removed(&self, _id: &str, shm_key: u64) {
        self.shared.push(Event::Removed(shm_key));
    }
}
