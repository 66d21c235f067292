//! An 8-connected distance-to-goal field over per-cell traversal costs that is repaired
//! incrementally when cell costs change (LPA*, Koenig and Likhachev, "Lifelong Planning A*",
//! AIJ 2004, without a start: every cell is repaired to consistency, because Hybrid A* reads the
//! field everywhere). [`weighted_distance_field`] is the from-scratch Dijkstra reference.
//!
//! Move costs, in cells (times the cell size for metres): each cell has a cost factor, `>= 1`, or
//! `f64::INFINITY` for a blocked cell. A move between neighbours `a` and `b` costs its step length
//! (1 orthogonal, `sqrt(2)` diagonal) times the mean of the two factors, `step * ((f_a + f_b) / 2)`,
//! which is symmetric, so the distance *to* the goal equals the distance *from* it. A diagonal
//! move needs both orthogonally adjacent cells traversable (no corner cutting); their factors do
//! not enter its cost. With factors 1 and infinity only, the field is bit for bit
//! [`super::distance_field`] with [`super::Connectivity::Eight`] (same steps, same sums).
//!
//! The repair keeps, per cell, `g` (the current distance) and `rhs` (the one-step lookahead
//! `min over neighbours n of g(n) + cost(cell, n)`, 0 at the goal). A cost change recomputes `rhs`
//! of the changed cell and of its eight neighbours (the only cells whose moves it touches) and
//! queues the inconsistent ones by `min(g, rhs)`. Popped over-consistent cells (`g > rhs`) take
//! `g = rhs` and lower their neighbours' `rhs`; under-consistent ones (`g < rhs`) are raised to
//! infinity and re-queued, and the neighbours that depended on them are recomputed. When the
//! queue is empty every cell is consistent: the field is the unique fixed point of the Bellman
//! equation, the same as from scratch.
//!
//! [`IncrementalField::update`] repairs the whole field at once. [`IncrementalField::update_deferred`]
//! only queues the repair; [`IncrementalField::distance_repaired`] then repairs just enough for
//! the cell asked about (LPA*'s stop rule: the queue's smallest key is at least the cell's key
//! and the cell is consistent), so a search that asks near the goal never pays for the cells far
//! behind the car whose distances the new cells changed. Either way an answer equals the
//! from-scratch value.
//!
//! Two refinements bound the work of the on-demand repair. [`IncrementalField::set_focus`]
//! orders it as D* Lite does (Koenig and Likhachev, "D* Lite", AAAI 2002): by distance to the
//! goal plus a lower bound of the distance on to the focus cell (the search's start), so the
//! cells between the goal and the car come before those beyond (3.7x fewer expansions in the
//! open-grid test; 7% fewer over the maze scenario's seeds, whose detours are long). And a
//! repair on demand that grows past a quarter of the grid is finished from scratch
//! (`IncrementalField::fallback_cells`): a repaired cell costs 2 to 6 cells of the
//! from-scratch Dijkstra (`dijkstra.rs`, a bucket queue), so a question never costs much more
//! than a new field. [`IncrementalField::update`] and [`IncrementalField::repair_all`] always
//! repair incrementally.

use super::Cell;
use super::indexed_heap::{IndexedHeap, Key, key_below};
use dijkstra::dijkstra_padded;

mod dijkstra;

/// Why an [`IncrementalField`] could not be built or updated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FieldError {
    /// The grid has no cells.
    #[error("the grid is empty")]
    EmptyGrid,
    /// The grid has more cells than the field can index (2^32 with its border).
    #[error("the grid is too large")]
    TooLarge,
    /// The cost list does not have one entry per cell.
    #[error("expected {expected} cell costs, found {found}")]
    CostCount {
        /// `columns * rows`.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// The cell size is not positive and finite.
    #[error("the cell size {0} m is not positive and finite")]
    CellSize(f64),
    /// The goal cell is not inside the grid.
    #[error("goal cell {0:?} is outside the grid")]
    GoalOutside(Cell),
    /// A changed cell is not inside the grid.
    #[error("cell {0:?} is outside the grid")]
    CellOutside(Cell),
    /// A cost is NaN or below 1 (infinity, blocked, is allowed).
    #[error("cell {0:?} has cost factor {1}, expected >= 1 or infinity")]
    BadCost(Cell, f64),
}

/// What one [`IncrementalField::update`] (or a from-scratch computation) did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RepairStats {
    /// Cost changes applied: entries whose factor differed from the cell's current one (a cell
    /// changed twice in one batch counts twice).
    pub changed_cells: usize,
    /// Queue pops that did work (a cell made consistent or raised): the measure of effort,
    /// comparable with [`WeightedField::expanded_cells`].
    pub expanded_cells: usize,
}

/// A from-scratch field and the cells its Dijkstra expanded.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightedField {
    /// Distance to the goal per cell, metres, row-major; `f64::INFINITY` when unreachable.
    pub distances_m: Vec<f64>,
    /// Cells settled (each reachable cell once).
    pub expanded_cells: usize,
}

/// Cost factors with a one-cell blocked border: padded index `(row + 1) * stride + column + 1`.
#[derive(Debug, Clone)]
struct PaddedCosts {
    factors: Vec<f64>,
    stride: usize,
    columns: usize,
    rows: usize,
}

impl PaddedCosts {
    fn new(columns: usize, rows: usize, costs: &[f64]) -> Result<Self, FieldError> {
        if columns == 0 || rows == 0 {
            return Err(FieldError::EmptyGrid);
        }
        let stride = columns.checked_add(2).ok_or(FieldError::TooLarge)?;
        let padded_len = rows.checked_add(2).and_then(|r| r.checked_mul(stride)).ok_or(FieldError::TooLarge)?;
        if padded_len > u32::MAX as usize {
            return Err(FieldError::TooLarge);
        }
        let expected = columns * rows;
        if costs.len() != expected {
            return Err(FieldError::CostCount { expected, found: costs.len() });
        }
        let mut factors = vec![f64::INFINITY; padded_len];
        for (row, line) in costs.chunks(columns).enumerate() {
            for (column, &cost) in line.iter().enumerate() {
                check_cost((column, row), cost)?;
                factors[(row + 1) * stride + column + 1] = cost;
            }
        }
        Ok(Self { factors, stride, columns, rows })
    }

    fn index(&self, cell: Cell) -> usize {
        (cell.1 + 1) * self.stride + cell.0 + 1
    }

    fn unpadded(&self, index: usize) -> usize {
        (index / self.stride - 1) * self.columns + index % self.stride - 1
    }

    fn contains(&self, cell: Cell) -> bool {
        cell.0 < self.columns && cell.1 < self.rows
    }

    /// Calls `visit(neighbour, move_cost_in_cells)` for every legal move from `index` (a padded
    /// index of an inner cell). Blocked cells have no moves.
    #[inline]
    fn for_each_move(&self, index: usize, mut visit: impl FnMut(usize, f64)) {
        let f = &self.factors;
        let here = f[index];
        if here.is_infinite() {
            return;
        }
        let s = self.stride;
        let neighbours = [index + 1, index - 1, index + s, index - s];
        for next in neighbours {
            if f[next].is_finite() {
                visit(next, (here + f[next]) * 0.5);
            }
        }
        let right = f[index + 1].is_finite();
        let left = f[index - 1].is_finite();
        let up = f[index + s].is_finite();
        let down = f[index - s].is_finite();
        let diagonals = [
            (right && up, index + s + 1),
            (left && up, index + s - 1),
            (left && down, index - s - 1),
            (right && down, index - s + 1),
        ];
        for (open, next) in diagonals {
            if open && f[next].is_finite() {
                visit(next, std::f64::consts::SQRT_2 * ((here + f[next]) * 0.5));
            }
        }
    }

    /// The padded indices of the cell and its eight neighbours that lie inside the grid.
    fn neighbourhood(&self, index: usize) -> impl Iterator<Item = usize> + '_ {
        let s = self.stride;
        let all = [
            index,
            index + 1,
            index - 1,
            index + s,
            index - s,
            index + s + 1,
            index + s - 1,
            index - s - 1,
            index - s + 1,
        ];
        all.into_iter().filter(move |&i| self.is_inner(i))
    }

    fn is_inner(&self, index: usize) -> bool {
        let (row, column) = (index / self.stride, index % self.stride);
        (1..=self.rows).contains(&row) && (1..=self.columns).contains(&column)
    }
}

/// Scale of [`focus_distance`]: a margin that keeps the focus order's lower bound strict
/// through rounding (every move costs at least its octile length, so a scaled octile distance
/// falls short of any path's cost by at least 1e-6 cells per cell of length).
const FOCUS_SCALE: f64 = 1.0 - 1e-6;

/// The octile distance across `dx` columns and `dy` rows, in cells, scaled by [`FOCUS_SCALE`]:
/// a lower bound of every path's cost between two cells (moves cost their step length times
/// factors of at least 1), and consistent (it is a metric, and no move costs less than it).
fn focus_distance(dx: usize, dy: usize) -> f64 {
    let (long, short) = (dx.max(dy) as f64, dx.min(dy) as f64);
    (long + (std::f64::consts::SQRT_2 - 1.0) * short) * FOCUS_SCALE
}

fn check_cost(cell: Cell, cost: f64) -> Result<(), FieldError> {
    if cost >= 1.0 { Ok(()) } else { Err(FieldError::BadCost(cell, cost)) }
}

fn check_cell_size(cell_size_m: f64) -> Result<(), FieldError> {
    if cell_size_m.is_finite() && cell_size_m > 0.0 { Ok(()) } else { Err(FieldError::CellSize(cell_size_m)) }
}

/// The from-scratch reference: distance (metres) from every cell to `goal` under the move costs
/// of this module, by Dijkstra, with the number of cells it expanded. A blocked goal gives
/// infinity everywhere.
pub fn weighted_distance_field(
    columns: usize,
    rows: usize,
    costs: &[f64],
    goal: Cell,
    cell_size_m: f64,
) -> Result<WeightedField, FieldError> {
    check_cell_size(cell_size_m)?;
    let padded = PaddedCosts::new(columns, rows, costs)?;
    if !padded.contains(goal) {
        return Err(FieldError::GoalOutside(goal));
    }
    let (g, expanded_cells) = dijkstra_padded(&padded, padded.index(goal));
    let mut distances_m = Vec::with_capacity(columns * rows);
    for row in 0..rows {
        for column in 0..columns {
            distances_m.push(g[padded.index((column, row))] * cell_size_m);
        }
    }
    Ok(WeightedField { distances_m, expanded_cells })
}

/// A distance-to-goal field kept consistent under cell-cost changes (see the module docs).
#[derive(Debug, Clone)]
pub struct IncrementalField {
    costs: PaddedCosts,
    cell_size_m: f64,
    goal: usize,
    /// Current distance per padded cell, in cells.
    g: Vec<f64>,
    /// One-step lookahead per padded cell, in cells.
    rhs: Vec<f64>,
    /// `g` times the cell size, unpadded row-major: what [`IncrementalField::field`] returns.
    field_m: Vec<f64>,
    /// The inconsistent cells (`g != rhs`), each once, at [`Self::key`] (or below it, when
    /// queued before the focus last moved).
    queue: IndexedHeap,
    /// The padded (column, row) the on-demand repair is focused on (see [`Self::set_focus`]).
    focus: Option<(usize, usize)>,
    /// What the focus moves since the queue was last empty add to every key (D* Lite's `k_m`),
    /// in cells.
    focus_moved: f64,
    /// Cells expanded since the last batch of changes or since the queue was last empty (see
    /// [`Self::repair_while`]).
    pending_work: usize,
    /// Work done since construction: cells expanded by repairs (eager or on demand).
    repaired_cells: usize,
}

impl IncrementalField {
    /// The field of `costs` (row-major, `columns * rows` factors, each `>= 1` or infinity) towards
    /// `goal`, computed from scratch. A blocked goal is allowed (every distance is infinite until
    /// it is unblocked).
    pub fn new(columns: usize, rows: usize, costs: &[f64], goal: Cell, cell_size_m: f64) -> Result<Self, FieldError> {
        check_cell_size(cell_size_m)?;
        let costs = PaddedCosts::new(columns, rows, costs)?;
        if !costs.contains(goal) {
            return Err(FieldError::GoalOutside(goal));
        }
        let goal = costs.index(goal);
        let queue = IndexedHeap::new(costs.factors.len());
        let mut field = Self {
            field_m: Vec::new(),
            g: Vec::new(),
            rhs: Vec::new(),
            costs,
            cell_size_m,
            goal,
            queue,
            focus: None,
            focus_moved: 0.0,
            pending_work: 0,
            repaired_cells: 0,
        };
        field.recompute();
        Ok(field)
    }

    /// Dijkstra from the goal; `rhs = g` is then consistent everywhere. Returns the expansions.
    fn recompute(&mut self) -> usize {
        let (g, expanded_cells) = dijkstra_padded(&self.costs, self.goal);
        self.rhs.clone_from(&g);
        self.g = g;
        self.queue.clear();
        self.focus_moved = 0.0;
        self.pending_work = 0;
        let (columns, rows) = (self.costs.columns, self.costs.rows);
        self.field_m = Vec::with_capacity(columns * rows);
        for row in 0..rows {
            for column in 0..columns {
                self.field_m.push(self.g[self.costs.index((column, row))] * self.cell_size_m);
            }
        }
        expanded_cells
    }

    /// Number of columns.
    #[must_use]
    pub fn columns(&self) -> usize {
        self.costs.columns
    }

    /// Number of rows.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.costs.rows
    }

    /// The goal cell.
    #[must_use]
    pub fn goal(&self) -> Cell {
        let index = self.costs.unpadded(self.goal);
        (index % self.costs.columns, index / self.costs.columns)
    }

    /// The cost factor of a cell (infinity outside the grid).
    #[must_use]
    pub fn cost(&self, cell: Cell) -> f64 {
        if self.costs.contains(cell) { self.costs.factors[self.costs.index(cell)] } else { f64::INFINITY }
    }

    /// Distance from `cell` to the goal, metres; infinity when unreachable, blocked or outside.
    /// Exact when [`Self::is_repaired`]; with a deferred repair pending use
    /// [`Self::distance_repaired`].
    #[must_use]
    pub fn distance(&self, cell: Cell) -> f64 {
        if self.costs.contains(cell) { self.field_m[cell.1 * self.costs.columns + cell.0] } else { f64::INFINITY }
    }

    /// Every cell's distance to the goal, metres, row-major (infinity when unreachable); exact
    /// when [`Self::is_repaired`], possibly stale after [`Self::update_deferred`].
    #[must_use]
    pub fn field(&self) -> &[f64] {
        &self.field_m
    }

    /// Moves the goal and recomputes the field from scratch (`expanded_cells` counts Dijkstra's).
    pub fn set_goal(&mut self, goal: Cell) -> Result<RepairStats, FieldError> {
        if !self.costs.contains(goal) {
            return Err(FieldError::GoalOutside(goal));
        }
        self.goal = self.costs.index(goal);
        Ok(RepairStats { changed_cells: 0, expanded_cells: self.recompute() })
    }

    /// Applies `changes` (cell, new cost factor; a later entry for the same cell wins) and
    /// repairs the field to consistency (with any repair still pending from
    /// [`Self::update_deferred`]). The whole batch is checked first: on an error nothing changes.
    pub fn update(&mut self, changes: &[(Cell, f64)]) -> Result<RepairStats, FieldError> {
        let mut stats = self.update_deferred(changes)?;
        stats.expanded_cells = self.repair_all();
        Ok(stats)
    }

    /// Applies `changes` as [`Self::update`] does but only queues the repair: afterwards
    /// [`Self::distance_repaired`] answers exactly, while [`Self::field`] and [`Self::distance`]
    /// may be stale until [`Self::repair_all`] (see [`Self::is_repaired`]).
    pub fn update_deferred(&mut self, changes: &[(Cell, f64)]) -> Result<RepairStats, FieldError> {
        for &(cell, cost) in changes {
            if !self.costs.contains(cell) {
                return Err(FieldError::CellOutside(cell));
            }
            check_cost(cell, cost)?;
        }
        let mut stats = RepairStats::default();
        // The fallback weighs the repair that these changes start, not the small ones before
        // (a deferred queue may never empty, and their work is not wasted).
        self.pending_work = 0;
        let mut touched = Vec::new();
        for &(cell, cost) in changes {
            let index = self.costs.index(cell);
            // Bitwise: -0 and 0 cannot occur (costs are >= 1), infinities compare equal.
            if self.costs.factors[index] != cost {
                self.costs.factors[index] = cost;
                stats.changed_cells += 1;
                touched.push(index);
            }
        }
        let affected: Vec<usize> = touched.iter().flat_map(|&index| self.costs.neighbourhood(index)).collect();
        for index in affected {
            self.update_vertex(index);
        }
        Ok(stats)
    }

    /// Finishes any pending repair, incrementally (never from scratch: the caller asked for
    /// the repair); returns the cells it expanded.
    pub fn repair_all(&mut self) -> usize {
        self.repair_while(|_, _| true, false)
    }

    /// Pops and repairs while `more(self, smallest queued key)` and the queue is not empty;
    /// returns the cells expanded. With `fallback`, once the repair since the last batch of
    /// changes reaches [`Self::fallback_cells`], the field is computed from scratch instead,
    /// which leaves nothing pending; its Dijkstra's expansions count as repair work.
    fn repair_while(&mut self, mut more: impl FnMut(&Self, Key) -> bool, fallback: bool) -> usize {
        let mut expanded_cells = 0;
        while let Some(top) = self.queue.peek() {
            if !more(self, top.0) {
                break;
            }
            self.queue.pop();
            if self.process(top) {
                expanded_cells += 1;
                self.pending_work += 1;
                if fallback && self.pending_work >= self.fallback_cells() {
                    expanded_cells += self.recompute();
                    break;
                }
            }
        }
        if self.queue.is_empty() {
            self.pending_work = 0;
        }
        self.repaired_cells += expanded_cells;
        expanded_cells
    }

    /// The pending repair after which the rest is computed from scratch: a quarter of the
    /// cells. A repaired cell costs 2 to 6 times a cell of the from-scratch Dijkstra (measured,
    /// release: 73 against 36 ns over the incremental bench's 200 x 200 drive, 960 against
    /// 170 ns when a wall cuts a 400 x 400 grid in two and every cell is raised, then lowered),
    /// so a repair that has done this much work may well need more than a new field; switching
    /// then (the ski-rental rule) bounds a repair at about 1.5 to 2.5 times a new field, while
    /// the small repairs (the common case) never reach it.
    fn fallback_cells(&self) -> usize {
        (self.costs.columns * self.costs.rows / 4).max(1)
    }

    /// True when no repair is pending: [`Self::field`] and [`Self::distance`] are exact.
    #[must_use]
    pub fn is_repaired(&self) -> bool {
        self.queue.is_empty()
    }

    /// Distance from `cell` to the goal, metres, exact even with a repair pending: repairs only
    /// as far as this cell needs, or computes the field from scratch once the repair since the
    /// last changes has grown past [`Self::fallback_cells`]. Infinity when unreachable, blocked
    /// or outside (an unreachable cell finishes the pending repair).
    pub fn distance_repaired(&mut self, cell: Cell) -> f64 {
        if !self.costs.contains(cell) {
            return f64::INFINITY;
        }
        let index = self.costs.index(cell);
        // LPA*'s stop rule: the cell is consistent and no queued key is below its key.
        self.repair_while(|field, top| field.g[index] != field.rhs[index] || key_below(top, field.key(index)), true);
        self.field_m[cell.1 * self.costs.columns + cell.0]
    }

    /// Cells expanded by repairs since construction (by [`Self::update`], [`Self::repair_all`]
    /// and [`Self::distance_repaired`], their from-scratch fallbacks included; not
    /// [`Self::new`]'s or [`Self::set_goal`]'s computations).
    #[must_use]
    pub fn repaired_cells(&self) -> usize {
        self.repaired_cells
    }

    /// `rhs` from the neighbours' `g`, then queued when inconsistent.
    fn update_vertex(&mut self, index: usize) {
        let rhs = if index == self.goal {
            if self.costs.factors[index].is_finite() { 0.0 } else { f64::INFINITY }
        } else {
            let g = &self.g;
            let mut best = f64::INFINITY;
            self.costs.for_each_move(index, |next, step| best = best.min(g[next] + step));
            best
        };
        self.rhs[index] = rhs;
        self.queue_if_inconsistent(index);
    }

    /// Keeps the queue's invariant for `index`: queued at its key when inconsistent, out of the
    /// queue when consistent.
    fn queue_if_inconsistent(&mut self, index: usize) {
        let (g, rhs) = (self.g[index], self.rhs[index]);
        if g == rhs {
            self.queue.remove(index as u32);
        } else {
            self.queue.set(index as u32, self.key(index));
        }
    }

    /// The repair order of a padded cell: `(m + h + k_m, m)` with `m = min(g, rhs)`, `h` the
    /// focus distance ([`focus_distance`]; 0 without a focus) and `k_m` [`Self::focus_moved`].
    /// Without a focus this is `(m, m)`: plain LPA* order.
    fn key(&self, index: usize) -> Key {
        let m = self.g[index].min(self.rhs[index]);
        let h = self.focus.map_or(0.0, |(column, row)| {
            let stride = self.costs.stride;
            focus_distance(column.abs_diff(index % stride), row.abs_diff(index / stride))
        });
        (m + h + self.focus_moved, m)
    }

    /// Focuses the on-demand repair ([`Self::distance_repaired`]) on `cell`, the place the next
    /// questions are about (the car's cell, for a search from there): the repair then orders the
    /// cells by distance to the goal plus a lower bound of the distance on to `cell` (D* Lite,
    /// Koenig and Likhachev 2002, with the focus as its start), so it repairs the cells between
    /// the goal and `cell` before those beyond either, instead of every cell nearer the goal than
    /// `cell`. Answers stay exact for every cell; only the work they take changes. A cell outside
    /// the grid is ignored.
    pub fn set_focus(&mut self, cell: Cell) {
        if !self.costs.contains(cell) {
            return;
        }
        let focus = (cell.0 + 1, cell.1 + 1);
        if self.queue.is_empty() {
            self.focus_moved = 0.0;
        } else if let Some((column, row)) = self.focus {
            // The queued keys stay lower bounds of their keys under the new focus.
            self.focus_moved += focus_distance(column.abs_diff(focus.0), row.abs_diff(focus.1));
        }
        self.focus = Some(focus);
    }

    fn set_g(&mut self, index: usize, g: f64) {
        self.g[index] = g;
        self.field_m[self.costs.unpadded(index)] = g * self.cell_size_m;
    }

    /// Handles one popped entry `(key, cell)`; false when it did no repair: the cell was
    /// consistent (the queue's invariant rules that out) or queued before the focus moved, with
    /// a key below its key now (it is queued again at that key).
    fn process(&mut self, (key, index): (Key, u32)) -> bool {
        let index = index as usize;
        let (g, rhs) = (self.g[index], self.rhs[index]);
        if g == rhs {
            return false;
        }
        let current = self.key(index);
        if key_below(key, current) {
            self.queue.set(index as u32, current);
            return false;
        }
        let mut neighbours = [(0usize, 0.0f64); 8];
        let mut count = 0;
        self.costs.for_each_move(index, |next, step| {
            neighbours[count] = (next, step);
            count += 1;
        });
        let neighbours = &neighbours[..count];
        if g > rhs {
            // Over-consistent: settle it and offer the neighbours the shorter way.
            self.set_g(index, rhs);
            for &(next, step) in neighbours {
                let candidate = rhs + step;
                if next != self.goal && candidate < self.rhs[next] {
                    self.rhs[next] = candidate;
                    self.queue_if_inconsistent(next);
                }
            }
        } else {
            // Under-consistent: raise it; neighbours whose lookahead came through it recompute.
            self.set_g(index, f64::INFINITY);
            self.update_vertex(index);
            for &(next, step) in neighbours {
                if next != self.goal && self.rhs[next] == g + step {
                    self.update_vertex(next);
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(columns: usize, rows: usize, costs: &[f64], goal: Cell) -> IncrementalField {
        IncrementalField::new(columns, rows, costs, goal, 0.5).expect("a valid field")
    }

    #[test]
    fn uniform_grid_is_octile_distance() {
        let f = field(5, 4, &[1.0; 20], (0, 0));
        assert_eq!(f.distance((0, 0)), 0.0);
        assert!((f.distance((4, 3)) - 0.5 * (1.0 + 3.0 * std::f64::consts::SQRT_2)).abs() < 1e-12);
        assert_eq!(f.distance((9, 0)), f64::INFINITY);
        assert_eq!(f.goal(), (0, 0));
    }

    #[test]
    fn factors_average_over_a_move() {
        // Moving from a cost-3 cell to the cost-1 goal costs (3 + 1) / 2 cells.
        let mut f = field(2, 1, &[1.0, 3.0], (0, 0));
        assert!((f.distance((1, 0)) - 0.5 * 2.0).abs() < 1e-12);
        let stats = f.update(&[((1, 0), 1.0)]).expect("valid");
        assert_eq!(stats.changed_cells, 1);
        assert!((f.distance((1, 0)) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn goal_blocked_and_unblocked() {
        let mut f = field(3, 3, &[1.0; 9], (1, 1));
        f.update(&[((1, 1), f64::INFINITY)]).expect("valid");
        assert!(f.field().iter().all(|d| d.is_infinite()));
        f.update(&[((1, 1), 1.0)]).expect("valid");
        assert_eq!(f.field(), field(3, 3, &[1.0; 9], (1, 1)).field());
        let blocked = field(2, 2, &[f64::INFINITY, 1.0, 1.0, 1.0], (0, 0));
        assert!(blocked.field().iter().all(|d| d.is_infinite()));
    }

    #[test]
    fn everything_blocked_and_empty_changes() {
        let mut f = field(3, 2, &[f64::INFINITY; 6], (2, 1));
        assert!(f.field().iter().all(|d| d.is_infinite()));
        assert_eq!(f.update(&[]).expect("valid"), RepairStats::default());
        let all: Vec<_> = (0..6).map(|i| ((i % 3, i / 3), 1.0)).collect();
        f.update(&all).expect("valid");
        assert_eq!(f.field(), field(3, 2, &[1.0; 6], (2, 1)).field());
        // Re-applying the same costs changes nothing.
        assert_eq!(f.update(&all).expect("valid"), RepairStats::default());
    }

    #[test]
    fn bad_input_is_an_error_and_changes_nothing() {
        let check = |result: Result<IncrementalField, FieldError>, expected: FieldError| {
            assert_eq!(result.map(|_| ()), Err(expected));
        };
        check(IncrementalField::new(0, 3, &[], (0, 0), 1.0), FieldError::EmptyGrid);
        check(IncrementalField::new(2, 2, &[1.0; 3], (0, 0), 1.0), FieldError::CostCount { expected: 4, found: 3 });
        check(IncrementalField::new(2, 1, &[1.0; 2], (2, 0), 1.0), FieldError::GoalOutside((2, 0)));
        check(IncrementalField::new(2, 1, &[1.0; 2], (0, 0), 0.0), FieldError::CellSize(0.0));
        check(IncrementalField::new(2, 1, &[1.0, 0.5], (0, 0), 1.0), FieldError::BadCost((1, 0), 0.5));
        check(IncrementalField::new(usize::MAX, 2, &[], (0, 0), 1.0), FieldError::TooLarge);
        let mut f = field(3, 3, &[1.0; 9], (0, 0));
        let before = f.field().to_vec();
        assert_eq!(f.update(&[((0, 1), 2.0), ((3, 0), 1.0)]), Err(FieldError::CellOutside((3, 0))));
        assert!(matches!(f.update(&[((1, 1), f64::NAN)]), Err(FieldError::BadCost((1, 1), _))));
        assert_eq!(f.update(&[((1, 1), -1.0)]), Err(FieldError::BadCost((1, 1), -1.0)));
        assert_eq!(f.field(), &before[..]);
        assert_eq!(f.cost((0, 1)), 1.0);
        assert_eq!(f.set_goal((0, 3)), Err(FieldError::GoalOutside((0, 3))));
    }

    #[test]
    fn a_wall_that_opens_and_closes() {
        // A wall across the middle column with one gap; closing the gap cuts the right side off.
        let mut costs = vec![1.0; 5 * 5];
        for row in 0..4 {
            costs[row * 5 + 2] = f64::INFINITY;
        }
        let mut f = field(5, 5, &costs, (0, 0));
        assert!(f.distance((4, 0)).is_finite());
        let stats = f.update(&[((2, 4), f64::INFINITY)]).expect("valid");
        assert!(stats.expanded_cells > 0);
        assert!(f.distance((4, 0)).is_infinite() && f.distance((3, 3)).is_infinite());
        costs[4 * 5 + 2] = f64::INFINITY;
        let reference = weighted_distance_field(5, 5, &costs, (0, 0), 0.5).expect("valid");
        assert_eq!(f.field(), &reference.distances_m[..]);
        f.set_goal((4, 4)).expect("inside");
        assert!(f.distance((0, 0)).is_infinite() && f.distance((3, 0)).is_finite());
    }
}
