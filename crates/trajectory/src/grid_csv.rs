//! An [`OccupancyGrid`] as CSV text: the format [`OccupancyGrid::parse_csv`] reads (`0` free,
//! `1` occupied, the first line is row 0, the lowest y). Used to write the example grids and the
//! grids of recorded runs.

use common::maps::OccupancyGrid;

/// The grid as CSV: `0` free, `1` occupied, the first line is row 0 (the lowest y).
#[must_use]
pub fn grid_to_csv(grid: &OccupancyGrid) -> String {
    let mut text = String::with_capacity(grid.columns() * grid.rows() * 2);
    for row in 0..grid.rows() {
        for column in 0..grid.columns() {
            if column > 0 {
                text.push(',');
            }
            text.push(if grid.is_occupied(column, row) { '1' } else { '0' });
        }
        text.push('\n');
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::geometry::Vec2;

    #[test]
    fn csv_round_trips() {
        let mut grid = OccupancyGrid::new_free(4, 3, 0.5, Vec2::ZERO).unwrap();
        grid.set_occupied(1, 0, true);
        grid.set_occupied(3, 2, true);
        let text = grid_to_csv(&grid);
        assert_eq!(text, "0,1,0,0\n0,0,0,0\n0,0,0,1\n");
        let back = OccupancyGrid::parse_csv(&text, "grid.csv", 0.5, Vec2::ZERO).unwrap();
        assert_eq!(back, grid);
    }
}
