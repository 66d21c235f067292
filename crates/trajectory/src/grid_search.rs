//! Grid search on a [`common::maps::OccupancyGrid`]: A* and Dijkstra, 4- or 8-connected.
//!
//! Costs are in metres: an orthogonal step costs one cell size, a diagonal step `sqrt(2)` cell
//! sizes. Diagonal steps never cut a corner: both orthogonally adjacent cells must be free.
//! Every [`Heuristic`] offered is admissible and consistent for the connectivities it accepts
//! (by default Manhattan for 4-connected, octile for 8-connected), so A* returns the same cost
//! as Dijkstra. Ties on `f` are broken by the larger `g`
//! (deeper first) and then by the cell index, so results are deterministic.
//!
//! [`distance_field`] runs Dijkstra from one cell over the whole grid; Hybrid A* uses it as its
//! holonomic heuristic (see [`crate::hybrid_astar`]). [`incremental`] keeps such a field over
//! per-cell cost factors up to date as cells change ([`IncrementalField`], LPA*-style repair);
//! with factors 1 and infinity it equals [`distance_field`] bit for bit.

pub mod incremental;
mod indexed_heap;

pub use incremental::{FieldError, IncrementalField, RepairStats, WeightedField, weighted_distance_field};

use common::maps::OccupancyGrid;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A grid cell as (column, row).
pub type Cell = (usize, usize);

/// Which neighbours a cell has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Connectivity {
    /// Up, down, left, right.
    Four,
    /// The four orthogonal neighbours and the four diagonals (no corner cutting).
    Eight,
}

/// Why a grid search could not start.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GridSearchError {
    /// The grid has no cells.
    #[error("the grid is empty")]
    EmptyGrid,
    /// The start cell is not inside the grid.
    #[error("start cell {0:?} is outside the grid")]
    StartOutside(Cell),
    /// The goal cell is not inside the grid.
    #[error("goal cell {0:?} is outside the grid")]
    GoalOutside(Cell),
    /// The start cell is occupied.
    #[error("start cell {0:?} is inside an obstacle")]
    StartBlocked(Cell),
    /// The goal cell is occupied.
    #[error("goal cell {0:?} is inside an obstacle")]
    GoalBlocked(Cell),
    /// The grid has more cells than the search can index (2^32 with its border).
    #[error("the grid is too large to search")]
    TooLarge,
    /// The heuristic would overestimate with this connectivity.
    #[error("the {0:?} heuristic is not admissible for {1:?}-connected search")]
    InadmissibleHeuristic(Heuristic, Connectivity),
}

/// A path of cells from start to goal (both included) and its cost.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPath {
    /// The cells in order, from the start to the goal.
    pub cells: Vec<Cell>,
    /// Total cost, metres.
    pub cost_m: f64,
    /// How many cells were expanded (closed) by the search.
    pub expansions: usize,
}

/// A heap entry: ordered so that `BinaryHeap` pops the smallest `f`, then the largest `g`,
/// then the smallest index.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    f: f64,
    /// Only for tie-breaking (16-byte entries keep the heap compact); the exact cost is in `g`.
    g: f32,
    index: u32,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.total_cmp(&self.f).then_with(|| self.g.total_cmp(&other.g)).then_with(|| other.index.cmp(&self.index))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

fn check_cell(
    grid: &OccupancyGrid,
    cell: Cell,
    outside: fn(Cell) -> GridSearchError,
    blocked: fn(Cell) -> GridSearchError,
) -> Result<(), GridSearchError> {
    if cell.0 >= grid.columns() || cell.1 >= grid.rows() {
        return Err(outside(cell));
    }
    if grid.is_occupied(cell.0, cell.1) {
        return Err(blocked(cell));
    }
    Ok(())
}

fn validate(grid: &OccupancyGrid, start: Cell, goal: Cell) -> Result<(), GridSearchError> {
    if grid.columns() == 0 || grid.rows() == 0 {
        return Err(GridSearchError::EmptyGrid);
    }
    if (grid.columns() + 2).saturating_mul(grid.rows() + 2) > u32::MAX as usize {
        return Err(GridSearchError::TooLarge);
    }
    check_cell(grid, start, GridSearchError::StartOutside, GridSearchError::StartBlocked)?;
    check_cell(grid, goal, GridSearchError::GoalOutside, GridSearchError::GoalBlocked)
}

/// A* heuristics, all admissible and consistent for the connectivities they accept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Heuristic {
    /// No heuristic: A* becomes Dijkstra.
    Zero,
    /// Straight-line distance (admissible for both connectivities, less informed).
    Euclidean,
    /// |dx| + |dy|: exact on an empty 4-connected grid; rejected for 8-connected search.
    Manhattan,
    /// max + (sqrt 2 - 1) min: exact on an empty 8-connected grid, admissible for 4-connected.
    Octile,
}

impl Heuristic {
    /// The tightest admissible heuristic for a connectivity.
    #[must_use]
    pub fn best_for(connectivity: Connectivity) -> Self {
        match connectivity {
            Connectivity::Four => Heuristic::Manhattan,
            Connectivity::Eight => Heuristic::Octile,
        }
    }

    /// The estimate from `from` to `to`, in cell steps.
    #[must_use]
    pub fn steps(self, from: Cell, to: Cell) -> f64 {
        let dx = from.0.abs_diff(to.0) as f64;
        let dy = from.1.abs_diff(to.1) as f64;
        match self {
            Heuristic::Zero => 0.0,
            Heuristic::Euclidean => dx.hypot(dy),
            Heuristic::Manhattan => dx + dy,
            Heuristic::Octile => dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy),
        }
    }
}

/// The free cells with a one-cell occupied border, so that neighbour lookups need no bounds
/// checks. Padded index `p = (row + 1) * stride + column + 1`.
struct Padded {
    free: Vec<bool>,
    stride: usize,
}

impl Padded {
    fn new(grid: &OccupancyGrid) -> Self {
        let stride = grid.columns() + 2;
        let mut free = vec![false; stride * (grid.rows() + 2)];
        for (row, cells) in grid.cells().chunks(grid.columns()).enumerate() {
            let base = (row + 1) * stride + 1;
            for (slot, occupied) in free[base..base + cells.len()].iter_mut().zip(cells) {
                *slot = !occupied;
            }
        }
        Self { free, stride }
    }

    fn index(&self, cell: Cell) -> usize {
        (cell.1 + 1) * self.stride + cell.0 + 1
    }

    fn cell(&self, index: usize) -> Cell {
        (index % self.stride - 1, index / self.stride - 1)
    }

    /// Calls `visit(neighbour, step_cost_in_cells)` for every legal move from `index`.
    #[inline]
    fn for_each_move(&self, connectivity: Connectivity, index: usize, mut visit: impl FnMut(usize, f64)) {
        let s = self.stride;
        let free = &self.free;
        for next in [index + 1, index - 1, index + s, index - s] {
            if free[next] {
                visit(next, 1.0);
            }
        }
        if connectivity == Connectivity::Eight {
            let right = free[index + 1];
            let left = free[index - 1];
            let up = free[index + s];
            let down = free[index - s];
            // No corner cutting: both orthogonal cells next to the diagonal must be free.
            let diagonals = [
                (right && up, index + s + 1),
                (left && up, index + s - 1),
                (left && down, index - s - 1),
                (right && down, index - s + 1),
            ];
            for (open, next) in diagonals {
                if open && free[next] {
                    visit(next, std::f64::consts::SQRT_2);
                }
            }
        }
    }
}

fn search(
    grid: &OccupancyGrid,
    start: Cell,
    goal: Cell,
    connectivity: Connectivity,
    heuristic: Heuristic,
) -> Result<Option<GridPath>, GridSearchError> {
    validate(grid, start, goal)?;
    if heuristic == Heuristic::Manhattan && connectivity == Connectivity::Eight {
        return Err(GridSearchError::InadmissibleHeuristic(heuristic, connectivity));
    }
    let padded = Padded::new(grid);
    let count = padded.free.len();
    let start_index = padded.index(start);
    let goal_index = padded.index(goal);
    let h = |index: usize| heuristic.steps(padded.cell(index), goal);
    let mut g = vec![f64::INFINITY; count];
    let mut parent = vec![u32::MAX; count];
    let mut closed = vec![false; count];
    let mut heap = BinaryHeap::new();
    g[start_index] = 0.0;
    heap.push(Entry { f: h(start_index), g: 0.0, index: start_index as u32 });
    let mut expansions = 0;
    while let Some(Entry { index, .. }) = heap.pop() {
        let index = index as usize;
        if closed[index] {
            continue;
        }
        // With a consistent heuristic the first entry popped for a cell carries its best cost.
        let g_here = g[index];
        closed[index] = true;
        expansions += 1;
        if index == goal_index {
            let mut cells = vec![padded.cell(index)];
            let mut at = index;
            while parent[at] != u32::MAX {
                at = parent[at] as usize;
                cells.push(padded.cell(at));
            }
            cells.reverse();
            return Ok(Some(GridPath { cells, cost_m: g_here * grid.cell_size_m(), expansions }));
        }
        padded.for_each_move(connectivity, index, |next, step| {
            let candidate = g_here + step;
            if candidate < g[next] && !closed[next] {
                g[next] = candidate;
                parent[next] = index as u32;
                heap.push(Entry { f: candidate + h(next), g: candidate as f32, index: next as u32 });
            }
        });
    }
    Ok(None)
}

/// A* from `start` to `goal` with the best heuristic for the connectivity. `Ok(None)` when the
/// goal cannot be reached (found after at most one visit of every reachable cell).
pub fn astar(
    grid: &OccupancyGrid,
    start: Cell,
    goal: Cell,
    connectivity: Connectivity,
) -> Result<Option<GridPath>, GridSearchError> {
    search(grid, start, goal, connectivity, Heuristic::best_for(connectivity))
}

/// A* with a chosen heuristic; [`Heuristic::Manhattan`] with [`Connectivity::Eight`] is an error.
pub fn astar_with(
    grid: &OccupancyGrid,
    start: Cell,
    goal: Cell,
    connectivity: Connectivity,
    heuristic: Heuristic,
) -> Result<Option<GridPath>, GridSearchError> {
    search(grid, start, goal, connectivity, heuristic)
}

/// Dijkstra from `start` to `goal` (A* with a zero heuristic).
pub fn dijkstra(
    grid: &OccupancyGrid,
    start: Cell,
    goal: Cell,
    connectivity: Connectivity,
) -> Result<Option<GridPath>, GridSearchError> {
    search(grid, start, goal, connectivity, Heuristic::Zero)
}

/// Cost (metres) from every cell to `source` by Dijkstra over free cells, row-major;
/// `f64::INFINITY` for occupied or unreachable cells. `source` must be a free cell inside the grid.
pub fn distance_field(
    grid: &OccupancyGrid,
    source: Cell,
    connectivity: Connectivity,
) -> Result<Vec<f64>, GridSearchError> {
    validate(grid, source, source)?;
    let padded = Padded::new(grid);
    let mut g = vec![f64::INFINITY; padded.free.len()];
    let mut heap = BinaryHeap::new();
    let source_index = padded.index(source);
    g[source_index] = 0.0;
    heap.push(Entry { f: 0.0, g: 0.0, index: source_index as u32 });
    while let Some(Entry { f: g_here, index, .. }) = heap.pop() {
        let index = index as usize;
        if g_here > g[index] {
            continue;
        }
        padded.for_each_move(connectivity, index, |next, step| {
            let candidate = g_here + step;
            if candidate < g[next] {
                g[next] = candidate;
                heap.push(Entry { f: candidate, g: candidate as f32, index: next as u32 });
            }
        });
    }
    let cell_size_m = grid.cell_size_m();
    let mut field = Vec::with_capacity(grid.columns() * grid.rows());
    for row in 0..grid.rows() {
        for column in 0..grid.columns() {
            field.push(g[padded.index((column, row))] * cell_size_m);
        }
    }
    Ok(field)
}

/// True when every consecutive pair of cells is a legal move for `connectivity` on `grid`
/// (neighbours, free, no corner cutting). Used by the tests and useful for callers' checks.
#[must_use]
pub fn is_valid_path(grid: &OccupancyGrid, cells: &[Cell], connectivity: Connectivity) -> bool {
    if cells.iter().any(|&(c, r)| grid.is_occupied(c, r)) {
        return false;
    }
    let padded = Padded::new(grid);
    cells.windows(2).all(|pair| {
        let (a, b) = (padded.index(pair[0]), padded.index(pair[1]));
        let mut legal = false;
        padded.for_each_move(connectivity, a, |next, _| legal |= next == b);
        legal
    })
}

/// The cost (metres) of a cell path: cell size per orthogonal step, `sqrt(2)` cell sizes per diagonal.
#[must_use]
pub fn path_cost_m(grid: &OccupancyGrid, cells: &[Cell]) -> f64 {
    let steps: f64 = cells
        .windows(2)
        .map(|pair| if pair[0].0 != pair[1].0 && pair[0].1 != pair[1].1 { std::f64::consts::SQRT_2 } else { 1.0 })
        .sum();
    steps * grid.cell_size_m()
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::Vec2;

    fn grid(text: &str) -> OccupancyGrid {
        // Text rows are written top (highest row) first, like a picture.
        let lines: Vec<&str> = text.lines().rev().collect();
        OccupancyGrid::parse_csv(&lines.join("\n"), "test", 1.0, Vec2::ZERO).unwrap()
    }

    #[test]
    fn lesson_grid_four_connected() {
        // The lesson's first search grid (rows top to bottom), start top-left, goal bottom-right.
        let g = grid("0,0,1,0,0,0\n0,0,1,0,0,0\n0,0,0,0,1,0\n0,0,1,1,1,0\n0,0,0,0,1,0");
        let path = astar(&g, (0, 4), (5, 0), Connectivity::Four).unwrap().unwrap();
        assert_eq!(path.cost_m, 11.0);
        assert!(is_valid_path(&g, &path.cells, Connectivity::Four));
        let by_dijkstra = dijkstra(&g, (0, 4), (5, 0), Connectivity::Four).unwrap().unwrap();
        assert_eq!(by_dijkstra.cost_m, 11.0);
        assert!(path.expansions <= by_dijkstra.expansions);
    }

    #[test]
    fn diagonals_do_not_cut_corners() {
        let g = grid("1,0\n0,1");
        assert_eq!(astar(&g, (0, 0), (1, 1), Connectivity::Eight).unwrap(), None);
        let open = grid("0,0\n0,0");
        let path = astar(&open, (0, 0), (1, 1), Connectivity::Eight).unwrap().unwrap();
        assert!((path.cost_m - std::f64::consts::SQRT_2).abs() < 1e-12);
    }

    #[test]
    fn errors_and_no_path() {
        let g = grid("0,1,0\n0,1,0");
        assert_eq!(astar(&g, (0, 0), (2, 0), Connectivity::Eight).unwrap(), None);
        assert_eq!(astar(&g, (5, 0), (2, 0), Connectivity::Four), Err(GridSearchError::StartOutside((5, 0))));
        assert_eq!(astar(&g, (0, 0), (0, 9), Connectivity::Four), Err(GridSearchError::GoalOutside((0, 9))));
        assert_eq!(astar(&g, (1, 0), (2, 0), Connectivity::Four), Err(GridSearchError::StartBlocked((1, 0))));
        assert_eq!(dijkstra(&g, (0, 0), (1, 1), Connectivity::Four), Err(GridSearchError::GoalBlocked((1, 1))));
        let trivial = astar(&g, (0, 0), (0, 0), Connectivity::Four).unwrap().unwrap();
        assert_eq!((trivial.cells.len(), trivial.cost_m), (1, 0.0));
    }

    #[test]
    fn distance_field_matches_dijkstra() {
        let g = grid("0,0,1,0\n0,0,1,0\n0,0,0,0");
        let field = distance_field(&g, (3, 2), Connectivity::Eight).unwrap();
        for row in 0..3 {
            for column in 0..4 {
                let expected = dijkstra(&g, (column, row), (3, 2), Connectivity::Eight)
                    .unwrap_or(None)
                    .map_or(f64::INFINITY, |p| p.cost_m);
                assert!((field[g.index(column, row)] - expected).abs() < 1e-9 || expected.is_infinite());
            }
        }
    }
}
