//! A 4-ary min-heap of grid cells keyed by a pair of distances, with at most one entry per cell
//! and its key changed in place (an indexed priority queue): the queue of the LPA* repair.
//! Order: smallest key first (lexicographic, each part by `f64::total_cmp`), then smallest cell
//! index, so the pop sequence is deterministic and the same as a binary heap of
//! `(key, index)` entries with stale duplicates skipped. A lazy heap holds every key a cell was ever queued with; measured
//! on the maze scenario's repairs, its pops (each sifting a stale entry down a deep heap) were
//! 55% of the repair time. Four children per node halve the depth, and the children of a node
//! share a cache line. Measured (`cargo bench -p drive-stack-trajectory --bench incremental`):
//! the deferred repairs of the 200 x 200 drive take 4.2 ms instead of 8.0 ms with the lazy heap;
//! the eager repairs 58 ms instead of 55 ms, and a from-scratch Dijkstra is slower with it (22
//! against 14 ms at 400 x 400), so Dijkstra keeps the lazy heap.

/// Marks a cell that is not in the heap.
const ABSENT: u32 = u32::MAX;

/// Children per node.
const ARITY: usize = 4;

/// A key: compared by its first part, then its second.
pub(super) type Key = (f64, f64);

/// The queue (see the module docs) over cells `0..capacity`.
#[derive(Debug, Clone, Default)]
pub(super) struct IndexedHeap {
    /// `(key, cell)`, heap-ordered.
    entries: Vec<(Key, u32)>,
    /// Position of each cell in `entries`, [`ABSENT`] when not queued.
    position: Vec<u32>,
}

/// Whether key `a` is below key `b`.
#[inline(always)]
pub(super) fn key_below(a: Key, b: Key) -> bool {
    a.0.total_cmp(&b.0).then_with(|| a.1.total_cmp(&b.1)).is_lt()
}

/// Whether entry `a` comes before entry `b`.
#[inline(always)]
fn before(a: (Key, u32), b: (Key, u32)) -> bool {
    a.0.0.total_cmp(&b.0.0).then_with(|| a.0.1.total_cmp(&b.0.1)).then(a.1.cmp(&b.1)).is_lt()
}

impl IndexedHeap {
    /// An empty heap for cells `0..capacity` (at most `u32::MAX` cells).
    pub(super) fn new(capacity: usize) -> Self {
        debug_assert!(capacity <= ABSENT as usize);
        Self { entries: Vec::new(), position: vec![ABSENT; capacity] }
    }

    /// Empties the heap.
    pub(super) fn clear(&mut self) {
        for &(_, cell) in &self.entries {
            self.position[cell as usize] = ABSENT;
        }
        self.entries.clear();
    }

    /// True when nothing is queued.
    pub(super) fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The first entry, `(key, cell)`.
    pub(super) fn peek(&self) -> Option<(Key, u32)> {
        self.entries.first().copied()
    }

    /// Queues `cell` with `key`, or moves it to `key` when it is queued.
    pub(super) fn set(&mut self, cell: u32, key: Key) {
        let at = self.position[cell as usize];
        if at == ABSENT {
            let at = self.entries.len();
            self.entries.push((key, cell));
            self.sift_up(at);
        } else {
            let at = at as usize;
            let old = self.entries[at].0;
            self.entries[at].0 = key;
            if before((key, cell), (old, cell)) {
                self.sift_up(at);
            } else {
                self.sift_down(at);
            }
        }
    }

    /// Takes `cell` out of the heap if it is queued.
    pub(super) fn remove(&mut self, cell: u32) {
        let at = self.position[cell as usize];
        if at == ABSENT {
            return;
        }
        self.position[cell as usize] = ABSENT;
        let at = at as usize;
        let last = self.entries.pop().expect("a queued cell has an entry");
        if at < self.entries.len() {
            let removed = std::mem::replace(&mut self.entries[at], last);
            self.position[last.1 as usize] = at as u32;
            if before(last, removed) {
                self.sift_up(at);
            } else {
                self.sift_down(at);
            }
        }
    }

    /// Takes the first entry, `(key, cell)`.
    pub(super) fn pop(&mut self) -> Option<(Key, u32)> {
        let first = *self.entries.first()?;
        self.position[first.1 as usize] = ABSENT;
        let last = self.entries.pop().expect("not empty");
        if !self.entries.is_empty() {
            self.entries[0] = last;
            self.position[last.1 as usize] = 0;
            self.sift_down(0);
        }
        Some(first)
    }

    #[inline(always)]
    fn sift_up(&mut self, mut at: usize) {
        let moving = self.entries[at];
        while at > 0 {
            let parent = (at - 1) / ARITY;
            let above = self.entries[parent];
            if !before(moving, above) {
                break;
            }
            self.entries[at] = above;
            self.position[above.1 as usize] = at as u32;
            at = parent;
        }
        self.entries[at] = moving;
        self.position[moving.1 as usize] = at as u32;
    }

    #[inline(always)]
    fn sift_down(&mut self, mut at: usize) {
        let moving = self.entries[at];
        let len = self.entries.len();
        loop {
            let first_child = at * ARITY + 1;
            if first_child >= len {
                break;
            }
            let mut best = first_child;
            for child in first_child + 1..(first_child + ARITY).min(len) {
                if before(self.entries[child], self.entries[best]) {
                    best = child;
                }
            }
            let below = self.entries[best];
            if !before(below, moving) {
                break;
            }
            self.entries[at] = below;
            self.position[below.1 as usize] = at as u32;
            at = best;
        }
        self.entries[at] = moving;
        self.position[moving.1 as usize] = at as u32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[derive(Debug, Clone)]
    enum Op {
        Set(u32, Key),
        Remove(u32),
        Pop,
    }

    /// Distances with ties (small whole numbers) and infinity.
    fn distance() -> impl Strategy<Value = f64> {
        prop_oneof![0.0..50.0f64, Just(f64::INFINITY), (0u32..5).prop_map(f64::from)]
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            (0u32..40, distance(), distance()).prop_map(|(cell, first, second)| Op::Set(cell, (first, second))),
            (0u32..40).prop_map(Op::Remove),
            Just(Op::Pop),
        ]
    }

    proptest! {
        /// Against a sorted map of the current keys: every pop is the smallest (key, cell).
        #[test]
        fn pops_the_smallest_current_key_then_the_smallest_cell(ops in proptest::collection::vec(op(), 0..300)) {
            let mut heap = IndexedHeap::new(40);
            let mut model: Vec<Option<Key>> = vec![None; 40];
            for op in ops {
                match op {
                    Op::Set(cell, key) => {
                        heap.set(cell, key);
                        model[cell as usize] = Some(key);
                    }
                    Op::Remove(cell) => {
                        heap.remove(cell);
                        model[cell as usize] = None;
                    }
                    Op::Pop => {
                        let expected = model
                            .iter()
                            .enumerate()
                            .filter_map(|(cell, key)| key.map(|key| (key, cell as u32)))
                            .reduce(|a, b| if before(b, a) { b } else { a });
                        prop_assert_eq!(heap.peek(), expected);
                        prop_assert_eq!(heap.pop(), expected);
                        if let Some((_, cell)) = expected {
                            model[cell as usize] = None;
                        }
                    }
                }
                prop_assert_eq!(heap.is_empty(), model.iter().all(Option::is_none));
            }
            heap.clear();
            prop_assert!(heap.is_empty() && heap.pop().is_none());
            heap.set(3, (1.0, 2.0));
            prop_assert_eq!(heap.pop(), Some(((1.0, 2.0), 3)));
            prop_assert!(key_below((1.0, 2.0), (1.0, 3.0)) && key_below((1.0, 9.0), (2.0, 0.0)));
            prop_assert!(!key_below((1.0, 2.0), (1.0, 2.0)));
        }
    }
}
