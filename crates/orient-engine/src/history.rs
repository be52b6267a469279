//! Per-stream attitude history: one entry per accepted sample, kept for
//! `history_s` behind the newest sample, queryable at any time inside it.
//! Every stream's ring is charged to one [`HistoryBudget`] (the daemon's
//! `--max-history-mb`), by its allocated capacity.

use crate::error::HistoryError;
use orient_core::quat::{Quat, Vec3};
use orient_core::rotation::slerp;
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Bytes of one history entry (what the budget counts an entry as).
pub const HISTORY_ENTRY_BYTES: usize = std::mem::size_of::<HistoryEntry>();

/// The most entries one stream keeps, whatever `history_s` says (64 MiB at
/// 64 bytes an entry): a 1 kHz stream with `history_s` = 3600 would otherwise
/// hold 3.6 M entries. When full, the oldest entries go first and the kept range
/// (reported in errors) shrinks accordingly.
pub const MAX_HISTORY_ENTRIES: usize = 1 << 20;

/// One accepted sample's result. 64 bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistoryEntry {
    /// Sample time, ns.
    pub t_ns: u64,
    /// Attitude after the sample (body → world).
    pub q: Quat,
    /// Body rate at the sample, body coordinates, rad/s.
    pub body_rate: Vec3,
}

/// An answer from the history: attitude and rate at `t_ns`, and how many
/// samples had been accepted at or before it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Interpolated {
    pub q: Quat,
    pub body_rate: Vec3,
    /// Index (from the oldest kept entry) of the last entry at or before `t_ns`.
    pub index: usize,
}

/// The global budget for kept history, in entries, shared by every stream's
/// ring. A ring is charged for the capacity it allocates (at least one entry,
/// taken when the stream is created), so the entries all streams hold in
/// memory never exceed the budget (restored streams excepted: they are
/// charged what they bring, even beyond it). Charges are taken when a ring
/// grows (doubling, so a few times in a stream's life) and returned when the
/// stream is replaced or deleted: the hot path never touches the counter.
#[derive(Debug)]
pub(crate) struct HistoryBudget {
    limit: usize,
    used: AtomicUsize,
}

impl HistoryBudget {
    pub fn new(limit_entries: usize) -> Self {
        Self {
            limit: limit_entries,
            used: AtomicUsize::new(0),
        }
    }

    pub fn limit(&self) -> usize {
        self.limit
    }

    pub fn used(&self) -> usize {
        self.used.load(Ordering::Relaxed)
    }

    /// Takes up to `want` entries; returns how many were taken (0 when full).
    fn take_up_to(&self, want: usize) -> usize {
        let mut got = 0;
        let _ = self
            .used
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |used| {
                got = want.min(self.limit.saturating_sub(used));
                (got > 0).then_some(used + got)
            });
        got
    }

    /// Takes exactly `n` entries, or nothing when they do not fit.
    pub fn take_exact(&self, n: usize) -> bool {
        self.used
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |used| {
                (used.checked_add(n)? <= self.limit).then_some(used + n)
            })
            .is_ok()
    }

    /// Charges `n` entries whether or not they fit (restored state, and an
    /// allocator that gave more than asked).
    fn force(&self, n: usize) {
        self.used.fetch_add(n, Ordering::AcqRel);
    }

    fn give_back(&self, n: usize) {
        self.used.fetch_sub(n, Ordering::AcqRel);
    }
}

#[derive(Debug)]
pub(crate) struct History {
    entries: VecDeque<HistoryEntry>,
    /// Entries charged to `budget`: always ≥ the ring's capacity.
    charged: usize,
    budget: Arc<HistoryBudget>,
}

impl Drop for History {
    fn drop(&mut self) {
        self.budget.give_back(self.charged);
    }
}

impl History {
    /// An empty history holding `charged` entries already taken from `budget`.
    pub fn new(budget: Arc<HistoryBudget>, charged: usize) -> Self {
        Self {
            entries: VecDeque::new(),
            charged,
            budget,
        }
    }

    /// A fresh, empty history that takes over one charged entry of `self`
    /// (a replaced stream's: a replace needs nothing new from the budget).
    pub fn take_fresh(&mut self) -> Self {
        let one = self.charged.min(1);
        self.charged -= one;
        Self::new(self.budget.clone(), one)
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn entries(&self) -> impl ExactSizeIterator<Item = &HistoryEntry> {
        self.entries.iter()
    }

    /// A restored history, charged to `budget` whatever is left in it.
    pub fn from_entries(entries: Vec<HistoryEntry>, budget: Arc<HistoryBudget>) -> Self {
        let entries: VecDeque<HistoryEntry> = entries.into();
        let charged = entries.capacity().max(1);
        budget.force(charged);
        Self {
            entries,
            charged,
            budget,
        }
    }

    /// Appends the newest entry and drops what fell out of `history_ns`,
    /// keeping one entry at or before the cut-off so that every time in
    /// `[newest − history_ns, newest]` can be interpolated. When the ring is
    /// full (the budget gave it no more room), its oldest entry goes first.
    pub fn push(&mut self, e: HistoryEntry, history_ns: u64) {
        let cutoff = e.t_ns.saturating_sub(history_ns);
        self.drop_before(cutoff);
        if self.entries.len() >= self.entries.capacity() {
            if self.entries.is_empty() {
                self.grow_to(1);
            } else {
                self.entries.pop_front();
            }
        }
        self.entries.push_back(e);
        self.drop_before(cutoff);
        while self.entries.len() > MAX_HISTORY_ENTRIES {
            self.entries.pop_front();
        }
    }

    /// Drops the entries before the last one at or before `cutoff`.
    fn drop_before(&mut self, cutoff: u64) {
        while self.entries.len() >= 2 && self.entries[1].t_ns <= cutoff {
            self.entries.pop_front();
        }
    }

    /// Makes room for `additional` more entries (called once per batch) as
    /// far as the budget allows: the capacity at least doubles when it grows
    /// and the budget has room for that (so growing is rare), and never
    /// passes what is charged.
    pub fn reserve(&mut self, additional: usize) {
        let cap = self.entries.capacity();
        let need = (self.entries.len() + additional).min(MAX_HISTORY_ENTRIES);
        if need <= cap {
            return;
        }
        // Doubling when the budget has room for it; otherwise only what is
        // needed, or what is left (a stream never takes more than it uses
        // from a budget others are short of).
        let want = need.max(2 * cap).min(MAX_HISTORY_ENTRIES);
        if self.budget.take_exact(want.saturating_sub(self.charged)) {
            self.charged = self.charged.max(want);
        } else {
            self.charged += self.budget.take_up_to(need.saturating_sub(self.charged));
        }
        self.grow_to(self.charged.min(want));
    }

    /// Grows the ring's capacity to `cap` (if larger), charging whatever the
    /// allocator gave beyond what is already charged.
    fn grow_to(&mut self, cap: usize) {
        if cap > self.entries.capacity() {
            self.entries.reserve_exact(cap - self.entries.len());
        }
        let got = self.entries.capacity();
        if got > self.charged {
            self.budget.force(got - self.charged);
            self.charged = got;
        }
    }

    /// The entries with `from_t_ns ≤ t_ns ≤ to_t_ns`, oldest first, at most
    /// `limit` of them, and the time of the first one left out (`None`: none
    /// was). Each is exactly what [`History::at`] answers at its time.
    pub fn range(
        &self,
        from_t_ns: u64,
        to_t_ns: u64,
        limit: usize,
    ) -> (Vec<HistoryEntry>, Option<u64>) {
        let start = self.entries.partition_point(|e| e.t_ns < from_t_ns);
        let end = self
            .entries
            .partition_point(|e| e.t_ns <= to_t_ns)
            .max(start);
        let take = (end - start).min(limit);
        let next = (end - start > take).then(|| self.entries[start + take].t_ns);
        (
            self.entries.range(start..start + take).copied().collect(),
            next,
        )
    }

    /// The attitude at `t_ns`: the stored one at a sample time, otherwise the
    /// slerp between the two samples around it (rate interpolated linearly).
    pub fn at(&self, t_ns: u64) -> Result<Interpolated, HistoryError> {
        let (Some(first), Some(last)) = (self.entries.front(), self.entries.back()) else {
            return Err(HistoryError::Empty { t_ns });
        };
        if t_ns < first.t_ns || t_ns > last.t_ns {
            return Err(HistoryError::OutOfRange {
                t_ns,
                oldest_t_ns: first.t_ns,
                newest_t_ns: last.t_ns,
            });
        }
        // First entry with t > t_ns; it exists unless t_ns == last.t_ns.
        let hi = self.entries.partition_point(|e| e.t_ns <= t_ns);
        let lo = &self.entries[hi - 1];
        if lo.t_ns == t_ns || hi == self.entries.len() {
            return Ok(Interpolated {
                q: lo.q,
                body_rate: lo.body_rate,
                index: hi - 1,
            });
        }
        let up = &self.entries[hi];
        let f = (t_ns - lo.t_ns) as f64 / (up.t_ns - lo.t_ns) as f64;
        Ok(Interpolated {
            q: slerp(&lo.q, &up.q, f),
            body_rate: lo.body_rate + (up.body_rate - lo.body_rate) * f,
            index: hi - 1,
        })
    }
}
