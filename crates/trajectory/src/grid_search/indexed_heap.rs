//! A 4-ary min-heap of grid cells keyed by distance, with at most one entry per cell and its
//! key changed in place (an indexed priority queue): the queue of the distance fields' Dijkstra
//! and LPA* repair. Order: smallest key first (`f64::total_cmp`), then smallest cell index, so
//! the pop sequence is deterministic and the same as a binary heap of `(key, index)` pairs with
//! stale duplicates skipped. A lazy heap holds every key a cell was ever queued with; measured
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

/// The queue (see the module docs) over cells `0..capacity`.
#[derive(Debug, Clone, Default)]
pub(super) struct IndexedHeap {
    /// `(key, cell)`, heap-ordered.
    entries: Vec<(f64, u32)>,
    /// Position of each cell in `entries`, [`ABSENT`] when not queued.
    position: Vec<u32>,
}

/// Whether `a` comes before `b`.
#[inline(always)]
fn before(a: (f64, u32), b: (f64, u32)) -> bool {
    match a.0.total_cmp(&b.0) {
        std::cmp::Ordering::Less => true,
        std::cmp::Ordering::Greater => false,
        std::cmp::Ordering::Equal => a.1 < b.1,
    }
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
    pub(super) fn peek(&self) -> Option<(f64, u32)> {
        self.entries.first().copied()
    }

    /// Queues `cell` with `key`, or moves it to `key` when it is queued.
    pub(super) fn set(&mut self, cell: u32, key: f64) {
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
    pub(super) fn pop(&mut self) -> Option<(f64, u32)> {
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
        Set(u32, f64),
        Remove(u32),
        Pop,
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            (0u32..40, prop_oneof![0.0..50.0f64, Just(f64::INFINITY), (0u32..5).prop_map(f64::from)])
                .prop_map(|(cell, key)| Op::Set(cell, key)),
            (0u32..40).prop_map(Op::Remove),
            Just(Op::Pop),
        ]
    }

    proptest! {
        /// Against a sorted map of the current keys: every pop is the smallest (key, cell).
        #[test]
        fn pops_the_smallest_current_key_then_the_smallest_cell(ops in proptest::collection::vec(op(), 0..300)) {
            let mut heap = IndexedHeap::new(40);
            let mut model: Vec<Option<f64>> = vec![None; 40];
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
            heap.set(3, 1.0);
            prop_assert_eq!(heap.pop(), Some((1.0, 3)));
        }
    }
}
