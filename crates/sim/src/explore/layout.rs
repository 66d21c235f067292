//! The maps of the discovery runs, generated from a few numbers: a grid maze (the search
//! lesson's "maze unknown upfront") and a street network with a road block.
//!
//! Both give the true occupancy grid the scanner sees, what the car knows at the start (nothing
//! in a maze; the streets without the block in the street network), the landmark posts for the
//! particle filter and the start and goal. Generation is a pure function of the layout and a
//! seed, so a run is reproducible; the cell size and the sizes are checked, never assumed.

use common::geometry::{Pose2, Vec2};
use common::maps::OccupancyGrid;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The largest grid a layout may build, cells.
pub const MAX_CELLS: usize = 4_000_000;

/// A generated map: the truth, the prior knowledge, the landmark posts, start and goal.
#[derive(Debug, Clone)]
pub struct BuiltMap {
    /// What the scanner sees.
    pub truth: OccupancyGrid,
    /// What the car knows at the start: `None` when it knows nothing (every cell unknown);
    /// otherwise every cell is known free or occupied as this grid says.
    pub prior: Option<OccupancyGrid>,
    /// Points for the landmark map (wall posts, building corners).
    pub posts: Vec<Vec2>,
    /// The rear axle's start pose.
    pub start: Pose2,
    /// The goal position.
    pub goal: Vec2,
}

/// A grid maze of square corridor cells separated by walls, all cells connected (a spanning
/// tree by a randomised depth-first search, plus optional extra openings that make loops).
/// The start is the south-west cell's centre heading into its first opening, the goal the
/// north-east cell's centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MazeLayout {
    /// Maze cells west to east (2 to 40).
    pub cells_x: usize,
    /// Maze cells south to north (2 to 40).
    pub cells_y: usize,
    /// Free width of a corridor cell, metres.
    pub corridor_m: f64,
    /// Wall thickness, metres.
    pub wall_m: f64,
    /// Fraction (0 to 1) of the walls left standing by the spanning tree that are opened too.
    #[serde(default)]
    pub extra_openings: f64,
    /// Occupancy-grid cell size, metres.
    pub cell_size_m: f64,
}

/// A street network: `blocks_x` by `blocks_y` building blocks with streets around and between
/// them, buildings beyond the outer streets, and a block across the southern street
/// `block_ahead_m` ahead of the start. The start is on the southern street just east of the
/// western crossing, heading east; the goal is on the same street `goal_beyond_m` past the block,
/// so the only way there is to turn around in the street and go round a block.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StreetLayout {
    /// Building blocks west to east (1 to 10).
    pub blocks_x: usize,
    /// Building blocks south to north (1 to 10).
    pub blocks_y: usize,
    /// Side of a building block, metres.
    pub block_m: f64,
    /// Street width, kerb to kerb, metres.
    pub street_m: f64,
    /// Buildings beyond the outer streets, metres.
    pub margin_m: f64,
    /// Distance from the start to the road block, metres.
    pub block_ahead_m: f64,
    /// Depth of the road block along the street, metres.
    pub block_depth_m: f64,
    /// Distance from the road block to the goal, metres.
    pub goal_beyond_m: f64,
    /// Occupancy-grid cell size, metres.
    pub cell_size_m: f64,
}

fn positive(name: &str, value: f64) -> Result<f64, String> {
    if value.is_finite() && value > 0.0 { Ok(value) } else { Err(format!("{name} must be positive, found {value}")) }
}

fn grid_of(width_m: f64, height_m: f64, cell_m: f64) -> Result<OccupancyGrid, String> {
    let columns = (width_m / cell_m).ceil() as usize;
    let rows = (height_m / cell_m).ceil() as usize;
    if columns.saturating_mul(rows) > MAX_CELLS {
        return Err(format!("the map would have {columns} x {rows} cells (at most {MAX_CELLS})"));
    }
    OccupancyGrid::new_free(columns, rows, cell_m, Vec2::ZERO)
        .ok_or_else(|| format!("cannot build a {columns} x {rows} grid of {cell_m} m cells"))
}

/// Occupies every cell whose centre lies in [x0, x1] x [y0, y1] (only the cells in the box's
/// bounds are visited).
pub fn fill(grid: &mut OccupancyGrid, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) {
    let cell_m = grid.cell_size_m();
    let origin = grid.origin();
    let first = |low: f64, o: f64| (((low - o) / cell_m - 0.5).ceil().max(0.0)) as usize;
    let last = |high: f64, o: f64, n: usize| ((((high - o) / cell_m - 0.5).floor()) as i64).min(n as i64 - 1);
    let (c1, r1) = (last(x1, origin.x, grid.columns()), last(y1, origin.y, grid.rows()));
    if c1 < 0 || r1 < 0 {
        return;
    }
    for row in first(y0, origin.y)..=r1 as usize {
        for column in first(x0, origin.x)..=c1 as usize {
            grid.set_occupied(column, row, true);
        }
    }
}

impl MazeLayout {
    /// Distance between neighbouring corridor centres, metres.
    #[must_use]
    pub fn pitch_m(&self) -> f64 {
        self.corridor_m + self.wall_m
    }

    /// The centre of maze cell (i, j).
    #[must_use]
    pub fn cell_centre(&self, i: usize, j: usize) -> Vec2 {
        let pitch = self.pitch_m();
        Vec2::new(
            self.wall_m + (i as f64 + 0.5) * pitch - 0.5 * self.wall_m,
            self.wall_m + (j as f64 + 0.5) * pitch - 0.5 * self.wall_m,
        )
    }

    /// Builds the maze drawn from `seed`.
    pub fn build(&self, seed: u64) -> Result<BuiltMap, String> {
        for (name, n) in [("cells_x", self.cells_x), ("cells_y", self.cells_y)] {
            if !(2..=40).contains(&n) {
                return Err(format!("{name} must be 2 to 40, found {n}"));
            }
        }
        let corridor_m = positive("corridor_m", self.corridor_m)?;
        let wall_m = positive("wall_m", self.wall_m)?;
        let cell_m = positive("cell_size_m", self.cell_size_m)?;
        if !(0.0..=1.0).contains(&self.extra_openings) {
            return Err(format!("extra_openings must be 0 to 1, found {}", self.extra_openings));
        }
        if wall_m < cell_m {
            return Err(format!(
                "wall_m {wall_m} is thinner than a cell ({cell_m} m): the scanner would see through it"
            ));
        }
        let (nx, ny) = (self.cells_x, self.cells_y);
        let pitch = corridor_m + wall_m;
        let (width_m, height_m) = (nx as f64 * pitch + wall_m, ny as f64 * pitch + wall_m);
        let mut truth = grid_of(width_m, height_m, cell_m)?;
        let (east, north) = carve(nx, ny, self.extra_openings, seed);
        // Outer walls, then every wall the carving left: the east wall of cell (i, j) and its
        // north wall; posts at every corner.
        fill(&mut truth, (0.0, width_m), (0.0, wall_m));
        fill(&mut truth, (0.0, width_m), (height_m - wall_m, height_m));
        fill(&mut truth, (0.0, wall_m), (0.0, height_m));
        fill(&mut truth, (width_m - wall_m, width_m), (0.0, height_m));
        for j in 0..ny {
            for i in 0..nx {
                let (x0, y0) = (i as f64 * pitch, j as f64 * pitch);
                if i + 1 < nx && !east[j * nx + i] {
                    fill(&mut truth, (x0 + pitch, x0 + pitch + wall_m), (y0, y0 + pitch + wall_m));
                }
                if j + 1 < ny && !north[j * nx + i] {
                    fill(&mut truth, (x0, x0 + pitch + wall_m), (y0 + pitch, y0 + pitch + wall_m));
                }
            }
        }
        let posts = (0..=ny)
            .flat_map(|j| {
                (0..=nx).map(move |i| Vec2::new(i as f64 * pitch + 0.5 * wall_m, j as f64 * pitch + 0.5 * wall_m))
            })
            .collect();
        let heading_rad = if east[0] { 0.0 } else { std::f64::consts::FRAC_PI_2 };
        let start_centre = self.cell_centre(0, 0);
        Ok(BuiltMap {
            truth,
            prior: None,
            posts,
            start: Pose2::new(start_centre.x, start_centre.y, heading_rad),
            goal: self.cell_centre(nx - 1, ny - 1),
        })
    }
}

/// The openings of an `nx` x `ny` maze: `east[j * nx + i]` is open between (i, j) and (i + 1, j),
/// `north[...]` between (i, j) and (i, j + 1). A randomised depth-first search from (0, 0), then
/// each remaining inner wall opened with probability `extra`.
fn carve(nx: usize, ny: usize, extra: f64, seed: u64) -> (Vec<bool>, Vec<bool>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut east, mut north) = (vec![false; nx * ny], vec![false; nx * ny]);
    let mut visited = vec![false; nx * ny];
    let mut stack = vec![(0usize, 0usize)];
    visited[0] = true;
    while let Some(&(i, j)) = stack.last() {
        let mut options: Vec<(usize, usize)> = Vec::with_capacity(4);
        if i + 1 < nx && !visited[j * nx + i + 1] {
            options.push((i + 1, j));
        }
        if i > 0 && !visited[j * nx + i - 1] {
            options.push((i - 1, j));
        }
        if j + 1 < ny && !visited[(j + 1) * nx + i] {
            options.push((i, j + 1));
        }
        if j > 0 && !visited[(j - 1) * nx + i] {
            options.push((i, j - 1));
        }
        if options.is_empty() {
            stack.pop();
            continue;
        }
        let (a, b) = options[rng.random_range(0..options.len())];
        match (a.cmp(&i), b.cmp(&j)) {
            (std::cmp::Ordering::Greater, _) => east[j * nx + i] = true,
            (std::cmp::Ordering::Less, _) => east[j * nx + a] = true,
            (_, std::cmp::Ordering::Greater) => north[j * nx + i] = true,
            _ => north[b * nx + i] = true,
        }
        visited[b * nx + a] = true;
        stack.push((a, b));
    }
    if extra > 0.0 {
        for j in 0..ny {
            for i in 0..nx {
                if i + 1 < nx && !east[j * nx + i] && rng.random_range(0.0..1.0) < extra {
                    east[j * nx + i] = true;
                }
                if j + 1 < ny && !north[j * nx + i] && rng.random_range(0.0..1.0) < extra {
                    north[j * nx + i] = true;
                }
            }
        }
    }
    (east, north)
}

impl StreetLayout {
    /// Builds the street network (no randomness: the seed only moves the landmarks' jitter,
    /// which the world draws).
    pub fn build(&self) -> Result<BuiltMap, String> {
        for (name, n) in [("blocks_x", self.blocks_x), ("blocks_y", self.blocks_y)] {
            if !(1..=10).contains(&n) {
                return Err(format!("{name} must be 1 to 10, found {n}"));
            }
        }
        let block_m = positive("block_m", self.block_m)?;
        let street_m = positive("street_m", self.street_m)?;
        let margin_m = positive("margin_m", self.margin_m)?;
        let ahead_m = positive("block_ahead_m", self.block_ahead_m)?;
        let depth_m = positive("block_depth_m", self.block_depth_m)?;
        let beyond_m = positive("goal_beyond_m", self.goal_beyond_m)?;
        let cell_m = positive("cell_size_m", self.cell_size_m)?;
        let (bx, by) = (self.blocks_x, self.blocks_y);
        let pitch = block_m + street_m;
        let width_m = 2.0 * margin_m + bx as f64 * pitch + street_m;
        let height_m = 2.0 * margin_m + by as f64 * pitch + street_m;
        let start_x_m = margin_m + street_m + 5.0;
        let block_x_m = start_x_m + ahead_m;
        let goal_x_m = block_x_m + depth_m + beyond_m;
        if goal_x_m + 5.0 > width_m - margin_m - street_m {
            return Err(format!(
                "the goal ({goal_x_m:.1} m east) leaves the southern street: make block_ahead_m + block_depth_m + goal_beyond_m smaller or the blocks longer"
            ));
        }
        let mut known = grid_of(width_m, height_m, cell_m)?;
        fill(&mut known, (0.0, width_m), (0.0, margin_m));
        fill(&mut known, (0.0, width_m), (height_m - margin_m, height_m));
        fill(&mut known, (0.0, margin_m), (0.0, height_m));
        fill(&mut known, (width_m - margin_m, width_m), (0.0, height_m));
        let mut posts = Vec::new();
        for j in 0..by {
            for i in 0..bx {
                let x0 = margin_m + street_m + i as f64 * pitch;
                let y0 = margin_m + street_m + j as f64 * pitch;
                fill(&mut known, (x0, x0 + block_m), (y0, y0 + block_m));
                // Posts every quarter of a block side, half a metre inside the building.
                for k in 0..4 {
                    let t = k as f64 * 0.25 * block_m;
                    posts.push(Vec2::new(x0 + t + 0.5, y0 + 0.5));
                    posts.push(Vec2::new(x0 + block_m - 0.5, y0 + t + 0.5));
                    posts.push(Vec2::new(x0 + block_m - t - 0.5, y0 + block_m - 0.5));
                    posts.push(Vec2::new(x0 + 0.5, y0 + block_m - t - 0.5));
                }
            }
        }
        // Posts on the outer buildings' faces every block pitch.
        for i in 0..=bx {
            let x = margin_m + i as f64 * pitch + 0.5 * street_m;
            posts.push(Vec2::new(x, margin_m - 0.5));
            posts.push(Vec2::new(x, height_m - margin_m + 0.5));
        }
        for j in 0..=by {
            let y = margin_m + j as f64 * pitch + 0.5 * street_m;
            posts.push(Vec2::new(margin_m - 0.5, y));
            posts.push(Vec2::new(width_m - margin_m + 0.5, y));
        }
        let mut truth = known.clone();
        let street_y = (margin_m, margin_m + street_m);
        fill(&mut truth, (block_x_m, block_x_m + depth_m), street_y);
        let centre_y_m = margin_m + 0.5 * street_m;
        Ok(BuiltMap {
            truth,
            prior: Some(known),
            posts,
            start: Pose2::new(start_x_m, centre_y_m, 0.0),
            goal: Vec2::new(goal_x_m, centre_y_m),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use trajectory::grid_search::{Connectivity, distance_field};

    fn maze() -> MazeLayout {
        MazeLayout { cells_x: 6, cells_y: 5, corridor_m: 10.0, wall_m: 0.5, extra_openings: 0.0, cell_size_m: 0.25 }
    }

    #[test]
    fn every_maze_cell_is_reachable_from_the_start_and_the_walls_are_closed() {
        for seed in 0..20 {
            let built = maze().build(seed).expect("a valid maze");
            let grid = &built.truth;
            let start = grid.cell_of(built.start.position()).expect("start inside");
            assert!(!grid.is_occupied(start.0, start.1));
            let field = distance_field(grid, start, Connectivity::Eight).expect("free start");
            for j in 0..5 {
                for i in 0..6 {
                    let (c, r) = grid.cell_of(maze().cell_centre(i, j)).expect("inside");
                    assert!(field[r * grid.columns() + c].is_finite(), "seed {seed}: cell ({i}, {j}) unreachable");
                }
            }
            // A spanning tree: exactly cells - 1 openings, so the path to the goal is unique
            // and longer than the straight line.
            let goal = grid.cell_of(built.goal).expect("goal inside");
            assert!(field[goal.1 * grid.columns() + goal.0] >= built.goal.distance(built.start.position()));
            assert!(grid.is_occupied(0, 0) && grid.is_occupied(grid.columns() - 1, grid.rows() - 1));
        }
    }

    #[test]
    fn the_same_seed_draws_the_same_maze_and_another_seed_another() {
        let (a, b, c) = (maze().build(3).unwrap(), maze().build(3).unwrap(), maze().build(4).unwrap());
        assert_eq!(a.truth, b.truth);
        assert_ne!(a.truth, c.truth);
    }

    #[test]
    fn bad_layouts_are_errors_not_panics() {
        let bad = [
            MazeLayout { cells_x: 1, ..maze() },
            MazeLayout { corridor_m: f64::NAN, ..maze() },
            MazeLayout { wall_m: 0.1, ..maze() },
            MazeLayout { extra_openings: 2.0, ..maze() },
            MazeLayout { cells_x: 40, cells_y: 40, cell_size_m: 0.01, ..maze() },
        ];
        for layout in bad {
            assert!(layout.build(1).is_err(), "{layout:?}");
        }
    }

    fn streets() -> StreetLayout {
        StreetLayout {
            blocks_x: 2,
            blocks_y: 1,
            block_m: 50.0,
            street_m: 7.0,
            margin_m: 3.0,
            block_ahead_m: 40.0,
            block_depth_m: 2.0,
            goal_beyond_m: 15.0,
            cell_size_m: 0.25,
        }
    }

    #[test]
    fn the_road_block_is_in_the_truth_only_and_the_goal_stays_reachable_round_the_block() {
        let built = streets().build().expect("a valid street network");
        let prior = built.prior.as_ref().expect("the streets are known");
        let start = built.truth.cell_of(built.start.position()).unwrap();
        let goal = built.truth.cell_of(built.goal).unwrap();
        let known = distance_field(prior, start, Connectivity::Eight).unwrap();
        let truth = distance_field(&built.truth, start, Connectivity::Eight).unwrap();
        let at = |field: &[f64]| field[goal.1 * built.truth.columns() + goal.0];
        let (direct_m, around_m) = (at(&known), at(&truth));
        assert!((direct_m - (40.0 + 2.0 + 15.0)).abs() < 1.0, "{direct_m}");
        assert!(around_m.is_finite() && around_m > 2.0 * 57.0, "{around_m}");
        assert!(StreetLayout { goal_beyond_m: 500.0, ..streets() }.build().is_err());
        assert!(StreetLayout { street_m: -1.0, ..streets() }.build().is_err());
    }
}
