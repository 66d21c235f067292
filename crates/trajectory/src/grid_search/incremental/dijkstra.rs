//! The from-scratch Dijkstra of the distance fields, over the padded costs of `incremental`.
//!
//! Every move costs at least 1 cell (its step length, 1 or `sqrt(2)`, times factors of at
//! least 1), so the cells can be settled by whole-cell buckets of distance (Dial's algorithm):
//! no cell of bucket `b` can lower another of the same bucket (its moves reach `b + 1` or
//! later), so each cell's distance is final when its bucket is reached, whatever the order
//! inside the bucket, and the distances are the same bits as a heap's: each is the smallest
//! of the same sums. A bucket push and pop cost O(1), against a heap's O(log n); measured
//! (`cargo bench -p drive-stack-trajectory --bench incremental -- distance_field`) a 400 x 400
//! field takes about a third of the binary heap's time. A circular array of buckets one
//! longer than the costliest move holds every pending distance; when that would be more than
//! [`MAX_BUCKETS`] (cost factors above about 700), the binary heap runs instead.

use super::PaddedCosts;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Most buckets the bucket queue uses.
const MAX_BUCKETS: usize = 1024;

/// Dijkstra from `goal` over padded costs; returns the padded distances (cells) and the cells
/// expanded (each reachable cell once).
pub(super) fn dijkstra_padded(costs: &PaddedCosts, goal: usize) -> (Vec<f64>, usize) {
    let max_factor = costs.factors.iter().copied().filter(|f| f.is_finite()).fold(1.0, f64::max);
    // The costliest move is a diagonal between two cells of the largest factor.
    let buckets = (std::f64::consts::SQRT_2 * max_factor).ceil() + 2.0;
    if buckets <= MAX_BUCKETS as f64 { by_buckets(costs, goal, buckets as usize) } else { by_heap(costs, goal) }
}

/// Dial's algorithm (see the module docs) with `buckets` circular buckets.
fn by_buckets(costs: &PaddedCosts, goal: usize, buckets: usize) -> (Vec<f64>, usize) {
    let mut g = vec![f64::INFINITY; costs.factors.len()];
    let mut settled = vec![false; costs.factors.len()];
    let mut expanded_cells = 0;
    if costs.factors[goal].is_infinite() {
        return (g, expanded_cells);
    }
    let mut queue: Vec<Vec<u32>> = vec![Vec::new(); buckets];
    let mut pending = 1usize;
    g[goal] = 0.0;
    queue[0].push(goal as u32);
    let mut bucket = 0usize;
    let mut cells = Vec::new();
    while pending > 0 {
        std::mem::swap(&mut cells, &mut queue[bucket % buckets]);
        pending -= cells.len();
        for &index in &cells {
            let index = index as usize;
            // A cell is queued once per drop of its distance: only the first entry in the
            // bucket of its final distance settles it.
            if settled[index] || g[index] as usize != bucket {
                continue;
            }
            settled[index] = true;
            expanded_cells += 1;
            let key = g[index];
            costs.for_each_move(index, |next, step| {
                let candidate = key + step;
                if candidate < g[next] {
                    g[next] = candidate;
                    queue[candidate as usize % buckets].push(next as u32);
                    pending += 1;
                }
            });
        }
        cells.clear();
        bucket += 1;
    }
    (g, expanded_cells)
}

/// A min-queue entry of [`by_heap`]: smallest key first, then smallest index (deterministic).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    key: f64,
    index: u32,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.key.total_cmp(&self.key).then_with(|| other.index.cmp(&self.index))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Dijkstra with a binary heap that holds a cell again when its distance drops and skips the
/// stale entries (measured faster from scratch than the repair queue's in-place updates).
fn by_heap(costs: &PaddedCosts, goal: usize) -> (Vec<f64>, usize) {
    let mut g = vec![f64::INFINITY; costs.factors.len()];
    let mut expanded_cells = 0;
    if costs.factors[goal].is_infinite() {
        return (g, expanded_cells);
    }
    let mut heap = BinaryHeap::new();
    g[goal] = 0.0;
    heap.push(Entry { key: 0.0, index: goal as u32 });
    while let Some(Entry { key, index }) = heap.pop() {
        let index = index as usize;
        if key > g[index] {
            continue;
        }
        expanded_cells += 1;
        costs.for_each_move(index, |next, step| {
            let candidate = key + step;
            if candidate < g[next] {
                g[next] = candidate;
                heap.push(Entry { key: candidate, index: next as u32 });
            }
        });
    }
    (g, expanded_cells)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A grid of 1..30 x 1..30 cells with mostly free, some blocked and some costly cells
    /// (factors up to 800, past the bucket limit), and a goal.
    fn grid() -> impl Strategy<Value = (PaddedCosts, usize)> {
        let cost =
            prop_oneof![4 => Just(1.0), 2 => Just(f64::INFINITY), 1 => Just(1.5), 1 => 1.0f64..4.0, 1 => 1.0f64..800.0];
        (1usize..30, 1usize..30)
            .prop_flat_map(move |(columns, rows)| {
                (Just(columns), Just(rows), proptest::collection::vec(cost.clone(), columns * rows), 0..columns * rows)
            })
            .prop_map(|(columns, rows, costs, goal)| {
                let padded = PaddedCosts::new(columns, rows, &costs).expect("valid costs");
                let goal = padded.index((goal % columns, goal / columns));
                (padded, goal)
            })
    }

    proptest! {
        /// The buckets give the heap's distances, bit for bit, and the same expansions.
        #[test]
        fn buckets_equal_the_heap((costs, goal) in grid()) {
            let (heap_g, heap_expanded) = by_heap(&costs, goal);
            let (bucket_g, bucket_expanded) = by_buckets(&costs, goal, 2 + (std::f64::consts::SQRT_2 * 800.0).ceil() as usize);
            prop_assert_eq!(bucket_expanded, heap_expanded);
            prop_assert!(bucket_g.iter().zip(&heap_g).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }

    #[test]
    fn costly_cells_take_the_heap_and_agree() {
        let mut costs = vec![1.0; 12];
        costs[5] = 2000.0;
        let padded = PaddedCosts::new(4, 3, &costs).expect("valid costs");
        let goal = padded.index((0, 0));
        let (g, expanded) = dijkstra_padded(&padded, goal);
        assert_eq!((g, expanded), by_heap(&padded, goal));
        let blocked = PaddedCosts::new(2, 1, &[f64::INFINITY, 1.0]).expect("valid costs");
        let (g, expanded) = dijkstra_padded(&blocked, blocked.index((0, 0)));
        assert_eq!(expanded, 0);
        assert!(g.iter().all(|d| d.is_infinite()));
    }
}
