//! Dynamic programming on an occupancy grid: the value function (cost-to-go from every free
//! cell to a goal) and the optimal policy (one action per cell), as in the lesson, plus the
//! stochastic variant solved by value iteration.
//!
//! Actions move one cell north (+y, row + 1), west, south or east. In the deterministic problem
//! every move costs one step, so the value of a cell is the number of steps to the goal and
//! following the policy reaches the goal in exactly that many steps. In the stochastic problem an
//! action succeeds with probability `p` and otherwise slips to one of the two perpendicular moves
//! (`(1 - p) / 2` each); a move into an obstacle or off the grid costs `collision_cost` (the
//! lesson's formulation: the blocked outcome is charged, the robot does not move on).
//!
//! [`turn_policy`] is the lesson's "left turn policy": a car on the grid that can only turn
//! right, go straight or turn left before each move, each with its own cost.

use crate::grid_search::Cell;
use common::maps::OccupancyGrid;
use std::collections::VecDeque;

/// One move of the grid robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Action {
    /// +y (row + 1).
    North,
    /// -x (column - 1).
    West,
    /// -y (row - 1).
    South,
    /// +x (column + 1).
    East,
}

impl Action {
    /// All actions, in the order ties are broken.
    pub const ALL: [Action; 4] = [Action::North, Action::West, Action::South, Action::East];

    /// The (column, row) offset of the move.
    #[must_use]
    pub fn offset(self) -> (isize, isize) {
        match self {
            Action::North => (0, 1),
            Action::West => (-1, 0),
            Action::South => (0, -1),
            Action::East => (1, 0),
        }
    }

    /// The move 90 degrees counter-clockwise (to the left).
    #[must_use]
    pub fn left(self) -> Action {
        match self {
            Action::North => Action::West,
            Action::West => Action::South,
            Action::South => Action::East,
            Action::East => Action::North,
        }
    }

    /// The move 90 degrees clockwise (to the right).
    #[must_use]
    pub fn right(self) -> Action {
        self.left().left().left()
    }

    /// The lesson's arrow for the action.
    #[must_use]
    pub fn arrow(self) -> char {
        match self {
            Action::North => '^',
            Action::West => '<',
            Action::South => 'v',
            Action::East => '>',
        }
    }

    /// The cell this action leads to, or `None` off the grid.
    #[must_use]
    pub fn apply(self, grid: &OccupancyGrid, cell: Cell) -> Option<Cell> {
        let (dc, dr) = self.offset();
        let column = cell.0.checked_add_signed(dc)?;
        let row = cell.1.checked_add_signed(dr)?;
        (column < grid.columns() && row < grid.rows()).then_some((column, row))
    }
}

/// Why a dynamic-programming problem is ill-posed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DpError {
    /// The grid has no cells.
    #[error("the grid is empty")]
    EmptyGrid,
    /// The goal is not inside the grid.
    #[error("goal cell {0:?} is outside the grid")]
    GoalOutside(Cell),
    /// The goal is occupied.
    #[error("goal cell {0:?} is inside an obstacle")]
    GoalBlocked(Cell),
    /// A parameter is out of range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
}

fn validate(grid: &OccupancyGrid, goal: Cell) -> Result<(), DpError> {
    if grid.columns() == 0 || grid.rows() == 0 {
        return Err(DpError::EmptyGrid);
    }
    if goal.0 >= grid.columns() || goal.1 >= grid.rows() {
        return Err(DpError::GoalOutside(goal));
    }
    if grid.is_occupied(goal.0, goal.1) {
        return Err(DpError::GoalBlocked(goal));
    }
    Ok(())
}

/// The deterministic value function and optimal policy.
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    columns: usize,
    rows: usize,
    goal: Cell,
    /// Steps to the goal per cell (row-major); `None` for obstacles and unreachable cells.
    values: Vec<Option<u32>>,
    /// The optimal action per cell; `None` at the goal, obstacles and unreachable cells.
    actions: Vec<Option<Action>>,
}

impl Policy {
    /// Computes the value function (steps to `goal`) and the optimal policy; ties between actions
    /// go to the first in [`Action::ALL`].
    pub fn compute(grid: &OccupancyGrid, goal: Cell) -> Result<Self, DpError> {
        validate(grid, goal)?;
        let (columns, rows) = (grid.columns(), grid.rows());
        let mut values = vec![None; columns * rows];
        let mut actions = vec![None; columns * rows];
        values[grid.index(goal.0, goal.1)] = Some(0);
        // Unit costs: the value sweep of the lesson converges to the breadth-first distances,
        // computed here in one pass.
        let mut queue = VecDeque::from([goal]);
        while let Some(cell) = queue.pop_front() {
            let value = values[grid.index(cell.0, cell.1)].expect("queued cells have values");
            for action in Action::ALL {
                if let Some(previous) = action.apply(grid, cell)
                    && !grid.is_occupied(previous.0, previous.1)
                    && values[grid.index(previous.0, previous.1)].is_none()
                {
                    values[grid.index(previous.0, previous.1)] = Some(value + 1);
                    queue.push_back(previous);
                }
            }
        }
        for row in 0..rows {
            for column in 0..columns {
                let Some(value) = values[grid.index(column, row)] else { continue };
                if value == 0 {
                    continue;
                }
                actions[grid.index(column, row)] = Action::ALL.into_iter().find(|action| {
                    action.apply(grid, (column, row)).and_then(|next| values[grid.index(next.0, next.1)])
                        == Some(value - 1)
                });
            }
        }
        Ok(Self { columns, rows, goal, values, actions })
    }

    /// The goal cell.
    #[must_use]
    pub fn goal(&self) -> Cell {
        self.goal
    }

    /// Steps from `cell` to the goal, or `None` (obstacle, unreachable, outside).
    #[must_use]
    pub fn value(&self, cell: Cell) -> Option<u32> {
        (cell.0 < self.columns && cell.1 < self.rows).then(|| self.values[cell.1 * self.columns + cell.0]).flatten()
    }

    /// The optimal action at `cell`, or `None` (goal, obstacle, unreachable, outside).
    #[must_use]
    pub fn action(&self, cell: Cell) -> Option<Action> {
        (cell.0 < self.columns && cell.1 < self.rows).then(|| self.actions[cell.1 * self.columns + cell.0]).flatten()
    }

    /// The policy as the lesson prints it: one line per row, the highest row first, arrows,
    /// `*` at the goal and a space elsewhere.
    #[must_use]
    pub fn to_arrows(&self) -> String {
        let mut text = String::new();
        for row in (0..self.rows).rev() {
            for column in 0..self.columns {
                let symbol = if (column, row) == self.goal {
                    '*'
                } else {
                    self.action((column, row)).map_or(' ', Action::arrow)
                };
                text.push(symbol);
            }
            text.push('\n');
        }
        text
    }
}

/// Parameters of the stochastic problem.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StochasticConfig {
    /// Probability that an action moves as commanded, in (0, 1].
    pub success_probability: f64,
    /// Cost of every action.
    pub step_cost: f64,
    /// Cost charged for an outcome that would enter an obstacle or leave the grid.
    pub collision_cost: f64,
    /// Value iteration stops when no value changes by more than this.
    pub tolerance: f64,
    /// Value iteration gives up (reporting `converged: false`) after this many sweeps.
    pub max_iterations: usize,
}

impl Default for StochasticConfig {
    /// The lesson's numbers: p = 0.5, step cost 1, collision cost 100, tolerance 1e-9.
    fn default() -> Self {
        Self {
            success_probability: 0.5,
            step_cost: 1.0,
            collision_cost: 100.0,
            tolerance: 1e-9,
            max_iterations: 100_000,
        }
    }
}

/// The stochastic value function and policy from value iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct StochasticPolicy {
    columns: usize,
    rows: usize,
    goal: Cell,
    values: Vec<f64>,
    actions: Vec<Option<Action>>,
    /// Sweeps performed.
    pub iterations: usize,
    /// Largest value change of the last sweep.
    pub residual: f64,
    /// True when the residual fell below the tolerance.
    pub converged: bool,
}

impl StochasticPolicy {
    /// Solves the stochastic problem by Gauss-Seidel value iteration to `config.tolerance`.
    pub fn compute(grid: &OccupancyGrid, goal: Cell, config: &StochasticConfig) -> Result<Self, DpError> {
        validate(grid, goal)?;
        let p = config.success_probability;
        if !(p > 0.0 && p <= 1.0) {
            return Err(DpError::InvalidParameter(format!("success_probability must be in (0, 1], got {p}")));
        }
        if !(config.step_cost.is_finite() && config.step_cost >= 0.0) {
            return Err(DpError::InvalidParameter(format!(
                "step_cost must be finite and >= 0, got {}",
                config.step_cost
            )));
        }
        if !(config.collision_cost.is_finite() && config.collision_cost >= 0.0) {
            return Err(DpError::InvalidParameter(format!(
                "collision_cost must be finite and >= 0, got {}",
                config.collision_cost
            )));
        }
        if !(config.tolerance > 0.0) {
            return Err(DpError::InvalidParameter(format!("tolerance must be > 0, got {}", config.tolerance)));
        }
        let (columns, rows) = (grid.columns(), grid.rows());
        let slip = 0.5 * (1.0 - p);
        // Free cells cut off from the goal would grow without bound: they are excluded (infinite
        // value, no action). Every outcome of a reachable cell is reachable, an obstacle or outside.
        let reachable = Policy::compute(grid, goal)?;
        let active = |cell: Cell| cell != goal && reachable.value(cell).is_some();
        // The lesson starts every value at the collision cost.
        let mut values = vec![config.collision_cost; columns * rows];
        values[grid.index(goal.0, goal.1)] = 0.0;
        let outcome = |values: &[f64], cell: Cell, action: Action| match action.apply(grid, cell) {
            Some(next) if !grid.is_occupied(next.0, next.1) => values[next.1 * columns + next.0],
            _ => config.collision_cost,
        };
        let expected = |values: &[f64], cell: Cell, action: Action| {
            config.step_cost
                + p * outcome(values, cell, action)
                + slip * (outcome(values, cell, action.left()) + outcome(values, cell, action.right()))
        };
        let mut iterations = 0;
        let mut residual = f64::INFINITY;
        while iterations < config.max_iterations && residual > config.tolerance {
            iterations += 1;
            residual = 0.0;
            for row in 0..rows {
                for column in 0..columns {
                    if !active((column, row)) {
                        continue;
                    }
                    let best = Action::ALL
                        .into_iter()
                        .map(|action| expected(&values, (column, row), action))
                        .fold(f64::INFINITY, f64::min);
                    let index = row * columns + column;
                    residual = residual.max((values[index] - best).abs());
                    values[index] = best;
                }
            }
        }
        let mut actions = vec![None; columns * rows];
        for row in 0..rows {
            for column in 0..columns {
                if !active((column, row)) {
                    continue;
                }
                let mut best: Option<(f64, Action)> = None;
                for action in Action::ALL {
                    let value = expected(&values, (column, row), action);
                    if best.is_none_or(|(b, _)| value < b) {
                        best = Some((value, action));
                    }
                }
                actions[row * columns + column] = best.map(|(_, action)| action);
            }
        }
        for (index, value) in values.iter_mut().enumerate() {
            if reachable.values[index].is_none() {
                *value = f64::INFINITY;
            }
        }
        Ok(Self { columns, rows, goal, values, actions, iterations, residual, converged: residual <= config.tolerance })
    }

    /// Expected cost to the goal from `cell`; infinite for obstacles, cells cut off from the goal
    /// and outside cells.
    #[must_use]
    pub fn value(&self, cell: Cell) -> f64 {
        if cell.0 < self.columns && cell.1 < self.rows {
            self.values[cell.1 * self.columns + cell.0]
        } else {
            f64::INFINITY
        }
    }

    /// The best action at `cell`; `None` at the goal, obstacles and outside.
    #[must_use]
    pub fn action(&self, cell: Cell) -> Option<Action> {
        (cell.0 < self.columns && cell.1 < self.rows).then(|| self.actions[cell.1 * self.columns + cell.0]).flatten()
    }

    /// The goal cell.
    #[must_use]
    pub fn goal(&self) -> Cell {
        self.goal
    }
}

/// A steering choice of the lesson's car on the grid: turn, then move one cell forward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum GridTurn {
    /// GridTurn right (clockwise), then move.
    Right,
    /// Keep the heading and move.
    Straight,
    /// GridTurn left (counter-clockwise), then move.
    Left,
}

impl GridTurn {
    /// All turns, in the order ties are broken.
    pub const ALL: [GridTurn; 3] = [GridTurn::Right, GridTurn::Straight, GridTurn::Left];

    /// The heading after the turn.
    #[must_use]
    pub fn apply(self, heading: Action) -> Action {
        match self {
            GridTurn::Right => heading.right(),
            GridTurn::Straight => heading,
            GridTurn::Left => heading.left(),
        }
    }

    /// The lesson's symbol: `R`, `#` or `L`.
    #[must_use]
    pub fn symbol(self) -> char {
        match self {
            GridTurn::Right => 'R',
            GridTurn::Straight => '#',
            GridTurn::Left => 'L',
        }
    }
}

/// Costs of the three turns (the lesson's left-turn policy uses right 2, straight 1, left 20).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TurnCosts {
    /// Cost of a right turn and move.
    pub right: f64,
    /// Cost of a straight move.
    pub straight: f64,
    /// Cost of a left turn and move.
    pub left: f64,
}

impl TurnCosts {
    fn of(&self, turn: GridTurn) -> f64 {
        match turn {
            GridTurn::Right => self.right,
            GridTurn::Straight => self.straight,
            GridTurn::Left => self.left,
        }
    }
}

/// The optimal route of the lesson's car from a start state to the goal cell.
#[derive(Debug, Clone, PartialEq)]
pub struct TurnPlan {
    /// Total cost.
    pub cost: f64,
    /// Each state visited before the goal with the turn taken there, in order.
    pub steps: Vec<(Cell, Action, GridTurn)>,
    /// The goal cell reached.
    pub goal: Cell,
}

impl TurnPlan {
    /// The route drawn as the lesson prints it: one line per row, the highest row first, the turn
    /// symbol at every visited cell, `*` at the goal and a space elsewhere.
    #[must_use]
    pub fn to_symbols(&self, grid: &OccupancyGrid) -> String {
        let mut symbols = vec![' '; grid.columns() * grid.rows()];
        for &((column, row), _, turn) in &self.steps {
            symbols[grid.index(column, row)] = turn.symbol();
        }
        symbols[grid.index(self.goal.0, self.goal.1)] = '*';
        let mut text = String::new();
        for row in (0..grid.rows()).rev() {
            text.extend(&symbols[grid.index(0, row)..grid.index(0, row) + grid.columns()]);
            text.push('\n');
        }
        text
    }
}

fn heading_index(heading: Action) -> usize {
    match heading {
        Action::North => 0,
        Action::West => 1,
        Action::South => 2,
        Action::East => 3,
    }
}

/// The lesson's "left turn policy": dynamic programming over (cell, heading) states where every
/// step turns (right, straight or left, each with its cost) and then moves one cell forward.
/// Returns the optimal route from `start` facing `heading` to `goal` (any final heading), or
/// `None` when the goal cannot be reached.
pub fn turn_policy(
    grid: &OccupancyGrid,
    start: Cell,
    heading: Action,
    goal: Cell,
    costs: &TurnCosts,
) -> Result<Option<TurnPlan>, DpError> {
    validate(grid, goal)?;
    if start.0 >= grid.columns() || start.1 >= grid.rows() || grid.is_occupied(start.0, start.1) {
        return Err(DpError::InvalidParameter(format!("start cell {start:?} is outside the grid or occupied")));
    }
    for (name, cost) in [("right", costs.right), ("straight", costs.straight), ("left", costs.left)] {
        if !(cost.is_finite() && cost >= 0.0) {
            return Err(DpError::InvalidParameter(format!("the {name} cost must be finite and >= 0, got {cost}")));
        }
    }
    // Value of every (cell, heading) state by Dijkstra backwards from the goal cell; the
    // lesson's repeated sweeps converge to the same values.
    let state = |cell: Cell, h: Action| (cell.1 * grid.columns() + cell.0) * 4 + heading_index(h);
    let mut value = vec![f64::INFINITY; grid.columns() * grid.rows() * 4];
    // The turn taken in each state and the state it leads to, set on strict improvement only, so
    // the pointers form a tree towards the goal (no zero-cost cycles).
    let mut next_of: Vec<Option<(GridTurn, usize)>> = vec![None; value.len()];
    let mut heap = std::collections::BinaryHeap::new();
    for h in Action::ALL {
        value[state(goal, h)] = 0.0;
        heap.push(std::cmp::Reverse((Ordered(0.0), state(goal, h))));
    }
    while let Some(std::cmp::Reverse((Ordered(v), s))) = heap.pop() {
        if v > value[s] {
            continue;
        }
        let cell = ((s / 4) % grid.columns(), s / 4 / grid.columns());
        let arrived_heading = Action::ALL[s % 4];
        // A predecessor faced `previous`, turned to `arrived_heading` and moved here.
        let Some(from) = arrived_heading.left().left().apply(grid, cell) else { continue };
        if grid.is_occupied(from.0, from.1) || from == goal {
            continue;
        }
        for turn in GridTurn::ALL {
            let previous = Action::ALL.into_iter().find(|p| turn.apply(*p) == arrived_heading);
            let Some(previous) = previous else { continue };
            let candidate = v + costs.of(turn);
            let p = state(from, previous);
            if candidate < value[p] {
                value[p] = candidate;
                next_of[p] = Some((turn, s));
                heap.push(std::cmp::Reverse((Ordered(candidate), p)));
            }
        }
    }
    let total = value[state(start, heading)];
    if total.is_infinite() {
        return Ok(None);
    }
    let mut steps = Vec::new();
    let mut at = state(start, heading);
    while let Some((turn, next)) = next_of[at] {
        steps.push((((at / 4) % grid.columns(), at / 4 / grid.columns()), Action::ALL[at % 4], turn));
        at = next;
    }
    Ok(Some(TurnPlan { cost: total, steps, goal }))
}

/// A totally ordered f64 for the heap.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ordered(f64);

impl Eq for Ordered {}

impl PartialOrd for Ordered {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Ordered {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::Vec2;

    fn grid(text: &str) -> OccupancyGrid {
        let lines: Vec<&str> = text.lines().rev().collect();
        OccupancyGrid::parse_csv(&lines.join("\n"), "test", 1.0, Vec2::ZERO).unwrap()
    }

    #[test]
    fn lesson_optimum_policy() {
        // The lesson's grid with the goal at the bottom-right corner.
        let g = grid("0,1,0,0,0,0\n0,1,0,0,0,0\n0,1,0,0,0,0\n0,1,0,0,0,0\n0,0,0,0,1,0");
        let policy = Policy::compute(&g, (5, 0)).unwrap();
        assert_eq!(policy.value((0, 4)), Some(11));
        assert_eq!(policy.value((1, 4)), None);
        assert_eq!(policy.to_arrows(), "v vvvv\nv vvvv\nv vvvv\nv >>>v\n>>^^ *\n");
    }

    #[test]
    fn lesson_left_turn_policy() {
        // The lesson's grid (rows top to bottom); the car starts at the bottom of the middle
        // road facing up; the goal is the left end of the cross road.
        let g = grid("1,1,1,0,0,0\n1,1,1,0,1,0\n0,0,0,0,0,0\n1,1,1,0,1,1\n1,1,1,0,1,1");
        let costs = TurnCosts { right: 2.0, straight: 1.0, left: 20.0 };
        let plan = turn_policy(&g, (3, 0), Action::North, (0, 2), &costs).unwrap().unwrap();
        assert_eq!(plan.to_symbols(&g), "   R#R\n   # #\n*####R\n   #  \n   #  \n");
        assert_eq!(plan.cost, 2.0 * 3.0 + 1.0 * 10.0);
        // A cheap left turn takes the direct route.
        let cheap_left = TurnCosts { left: 2.0, ..costs };
        let direct = turn_policy(&g, (3, 0), Action::North, (0, 2), &cheap_left).unwrap().unwrap();
        assert_eq!(direct.to_symbols(&g), "      \n      \n*##L  \n   #  \n   #  \n");
        // Regression: zero costs allow zero-cost loops; the route must still end at the goal.
        let free = TurnCosts { right: 0.0, straight: 0.0, left: 0.0 };
        let looped = turn_policy(&g, (3, 0), Action::North, (0, 2), &free).unwrap().unwrap();
        assert_eq!((looped.cost, looped.goal), (0.0, (0, 2)));
        assert!(turn_policy(&g, (0, 0), Action::North, (0, 2), &costs).is_err());
        assert!(turn_policy(&g, (3, 0), Action::North, (0, 2), &TurnCosts { left: f64::NAN, ..costs }).is_err());
    }

    #[test]
    fn stochastic_policy_avoids_walls() {
        let g = grid("0,0,0,0\n0,0,0,0\n0,0,0,0\n0,1,1,0");
        let config = StochasticConfig::default();
        let policy = StochasticPolicy::compute(&g, (3, 3), &config).unwrap();
        assert!(policy.converged, "residual {}", policy.residual);
        // The lesson's figures for this problem (goal top-right, p = 0.5, collision cost 100).
        let expected_top = [57.9029, 40.2784, 26.0665, 0.0];
        for (column, expected) in expected_top.iter().enumerate() {
            assert!((policy.value((column, 3)) - expected).abs() < 1e-3, "{column}: {}", policy.value((column, 3)));
        }
        // The lesson's policy, top row first.
        let arrows: Vec<String> = (0..4)
            .rev()
            .map(|row| {
                (0..4)
                    .map(|c| if (c, row) == (3, 3) { '*' } else { policy.action((c, row)).map_or(' ', Action::arrow) })
                    .collect()
            })
            .collect();
        assert_eq!(arrows, [">vv*", ">>^<", ">^^<", "^  ^"]);
        assert!(policy.value((1, 0)).is_infinite());
        let certain =
            StochasticPolicy::compute(&g, (3, 3), &StochasticConfig { success_probability: 1.0, ..config }).unwrap();
        assert!((certain.value((0, 0)) - 6.0).abs() < 1e-9);
        assert!(
            StochasticPolicy::compute(&g, (3, 3), &StochasticConfig { success_probability: 0.0, ..config }).is_err()
        );
        // A cell walled off from the goal gets no value instead of diverging.
        let walled = grid("0,1,0\n1,1,0\n0,0,0");
        let cut_off = StochasticPolicy::compute(&walled, (2, 2), &config).unwrap();
        assert!(cut_off.converged && cut_off.value((0, 2)).is_infinite() && cut_off.action((0, 2)).is_none());
        assert_eq!(Policy::compute(&g, (1, 0)), Err(DpError::GoalBlocked((1, 0))));
        assert_eq!(Policy::compute(&g, (9, 0)), Err(DpError::GoalOutside((9, 0))));
    }
}
