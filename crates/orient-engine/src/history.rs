//! Per-stream attitude history: one entry per accepted sample, kept for
//! `history_s` behind the newest sample, queryable at any time inside it.

use crate::error::HistoryError;
use orient_core::quat::{Quat, Vec3};
use orient_core::rotation::slerp;
use std::collections::VecDeque;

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

#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct History {
    entries: VecDeque<HistoryEntry>,
}

impl History {
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn entries(&self) -> impl ExactSizeIterator<Item = &HistoryEntry> {
        self.entries.iter()
    }

    pub fn from_entries(entries: Vec<HistoryEntry>) -> Self {
        Self {
            entries: entries.into(),
        }
    }

    /// Appends the newest entry and drops what fell out of `history_ns`,
    /// keeping one entry at or before the cut-off so that every time in
    /// `[newest − history_ns, newest]` can be interpolated.
    pub fn push(&mut self, e: HistoryEntry, history_ns: u64) {
        self.entries.push_back(e);
        let cutoff = e.t_ns.saturating_sub(history_ns);
        while self.entries.len() > MAX_HISTORY_ENTRIES
            || (self.entries.len() >= 2 && self.entries[1].t_ns <= cutoff)
        {
            self.entries.pop_front();
        }
    }

    /// Reserves room for `additional` more entries (called once per batch).
    pub fn reserve(&mut self, additional: usize) {
        self.entries.reserve(additional);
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
