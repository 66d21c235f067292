//! The map as a discovery run knows it: snapshots of the occupancy grid over time
//! ([`KnownMap`]), written to the recording as `foxglove.Grid` messages on `/map/known` and
//! drawn into `known-map.svg` (and `report.html`) as small multiples: the map at a few moments
//! of the run, the last one with the path driven and every replan's place.
//!
//! Cell values follow ROS's `nav_msgs/OccupancyGrid`, which Foxglove's "map" colour mode reads:
//! 0 free, 100 occupied, -1 unknown.

use crate::svg::escape;
use common::geometry::Vec2;
use common::scan::CellState;
use common::time::Stamp;
use std::fmt::Write as _;

/// Value of a free cell.
pub const FREE: i8 = 0;
/// Value of an occupied cell.
pub const OCCUPIED: i8 = 100;
/// Value of an unknown cell.
pub const UNKNOWN: i8 = -1;

/// Snapshots the report keeps at most (thinned to every other one when full).
pub const MAX_SNAPSHOTS: usize = 6;

/// One snapshot of the known map.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownMap {
    /// When.
    pub stamp: Stamp,
    /// Cells per row.
    pub columns: usize,
    /// Rows.
    pub rows: usize,
    /// Cell size, metres.
    pub cell_size_m: f64,
    /// Map position of cell (0, 0)'s lower-left corner.
    pub origin: Vec2,
    /// Row-major cells from the lowest row, [`FREE`], [`OCCUPIED`] or [`UNKNOWN`].
    pub cells: Vec<i8>,
}

impl KnownMap {
    /// A snapshot of `states` (row-major, `columns` per row).
    #[must_use]
    pub fn of_states(stamp: Stamp, columns: usize, cell_size_m: f64, origin: Vec2, states: &[CellState]) -> Self {
        let cells = states
            .iter()
            .map(|state| match state {
                CellState::Free => FREE,
                CellState::Occupied => OCCUPIED,
                CellState::Unknown => UNKNOWN,
            })
            .collect();
        let rows = states.len().checked_div(columns).unwrap_or(0);
        Self { stamp, columns, rows, cell_size_m, origin, cells }
    }

    /// The cells as the bytes of a `foxglove.Grid` (one `int8` per cell).
    #[must_use]
    pub fn bytes(&self) -> Vec<u8> {
        self.cells.iter().map(|&c| c.to_le_bytes()[0]).collect()
    }
}

/// Keeps at most [`MAX_SNAPSHOTS`] snapshots spread over the run: when full, every other one
/// is dropped and only every other later offer is kept, so the kept ones stay evenly spaced.
#[derive(Debug, Default)]
pub struct Snapshots {
    kept: Vec<std::sync::Arc<KnownMap>>,
    stride: usize,
    offered: usize,
    latest: Option<std::sync::Arc<KnownMap>>,
}

impl Snapshots {
    /// Offers the next snapshot.
    pub fn offer(&mut self, map: std::sync::Arc<KnownMap>) {
        let stride = self.stride.max(1);
        if self.offered.is_multiple_of(stride) {
            if self.kept.len() == MAX_SNAPSHOTS {
                let mut k = 0;
                self.kept.retain(|_| {
                    k += 1;
                    k % 2 == 1
                });
                self.stride = stride * 2;
            }
            if self.offered.is_multiple_of(self.stride.max(1)) {
                self.kept.push(std::sync::Arc::clone(&map));
            }
        }
        self.offered += 1;
        self.latest = Some(map);
    }

    /// The kept snapshots and the latest one, in time order (the latest once).
    #[must_use]
    pub fn to_draw(&self) -> Vec<std::sync::Arc<KnownMap>> {
        let mut maps = self.kept.clone();
        if let Some(latest) = &self.latest
            && maps.last().is_none_or(|last| last.stamp != latest.stamp)
        {
            maps.push(std::sync::Arc::clone(latest));
        }
        maps
    }
}

/// The report's file of the known map.
pub const KNOWN_MAP_FILE: &str = "known-map.svg";

/// What the report keeps of a discovery run for `known-map.svg`: the snapshots, the path
/// driven (a point every half metre, from the first snapshot on) and the replans' places.
#[derive(Debug, Default)]
pub struct Trail {
    snapshots: Snapshots,
    path: Vec<Vec2>,
    replans: Vec<Vec2>,
}

impl Trail {
    /// A snapshot of the map.
    pub fn map(&mut self, map: std::sync::Arc<KnownMap>) {
        self.snapshots.offer(map);
    }

    /// The ego's position after a tick (kept once the first snapshot arrived).
    pub fn position(&mut self, position: Vec2) {
        if self.snapshots.latest.is_some() && self.path.last().is_none_or(|last| last.distance(position) >= 0.5) {
            self.path.push(position);
        }
    }

    /// A replan at `position`.
    pub fn replan(&mut self, position: Vec2) {
        self.replans.push(position);
    }

    /// Writes [`KNOWN_MAP_FILE`] into `dir` when a snapshot arrived.
    pub fn write(&self, dir: &std::path::Path) -> std::io::Result<()> {
        let maps = self.snapshots.to_draw();
        if maps.is_empty() {
            return Ok(());
        }
        std::fs::write(dir.join(KNOWN_MAP_FILE), svg(&maps, &self.path, &self.replans))
    }
}

/// Width of one drawn snapshot, pixels.
const PANEL_PX: f64 = 360.0;

/// `known-map.svg`: each snapshot as a panel (free white, occupied black, unknown grey, runs of
/// equal cells merged into one rectangle per row), the last one with `path` (the positions
/// driven) in blue and `replans` (positions) as red dots.
#[must_use]
pub fn svg(maps: &[std::sync::Arc<KnownMap>], path: &[Vec2], replans: &[Vec2]) -> String {
    let Some(first) = maps.first() else { return String::new() };
    let width_m = first.columns as f64 * first.cell_size_m;
    let height_m = first.rows as f64 * first.cell_size_m;
    let scale = PANEL_PX / width_m.max(height_m).max(1e-9);
    let (panel_w, panel_h) = (width_m * scale, height_m * scale);
    let columns_of_panels = maps.len().min(3);
    let rows_of_panels = maps.len().div_ceil(3);
    let (total_w, total_h) = (columns_of_panels as f64 * (panel_w + 10.0), rows_of_panels as f64 * (panel_h + 28.0));
    let mut out = String::new();
    let _ = write!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" id="known-map" width="{total_w:.0}" height="{total_h:.0}" viewBox="0 0 {total_w:.1} {total_h:.1}" shape-rendering="crispEdges"><title>The map as known over time</title>"#
    );
    for (k, map) in maps.iter().enumerate() {
        let x0 = (k % 3) as f64 * (panel_w + 10.0);
        let y0 = (k / 3) as f64 * (panel_h + 28.0) + 18.0;
        let known = map.cells.iter().filter(|&&c| c != UNKNOWN).count();
        let label = format!(
            "t = {:.0} s, {:.0}% known",
            map.stamp.as_secs_f64(),
            100.0 * known as f64 / map.cells.len().max(1) as f64
        );
        let _ = write!(
            out,
            r#"<text x="{x0:.1}" y="{:.1}" font-size="12" font-family="sans-serif">{}</text>"#,
            y0 - 5.0,
            escape(&label)
        );
        let _ =
            write!(out, r##"<rect x="{x0:.1}" y="{y0:.1}" width="{panel_w:.1}" height="{panel_h:.1}" fill="#bbb"/>"##);
        let cell_px = map.cell_size_m * scale;
        for row in 0..map.rows {
            let cells = &map.cells[row * map.columns..(row + 1) * map.columns];
            let y = y0 + panel_h - (row + 1) as f64 * cell_px;
            let mut start = 0;
            while start < cells.len() {
                let value = cells[start];
                let end = cells[start..].iter().position(|&c| c != value).map_or(cells.len(), |n| start + n);
                if value != UNKNOWN {
                    let fill = if value == OCCUPIED { "#000" } else { "#fff" };
                    let _ = write!(
                        out,
                        r#"<rect x="{:.2}" y="{y:.2}" width="{:.2}" height="{:.2}" fill="{fill}"/>"#,
                        x0 + start as f64 * cell_px,
                        (end - start) as f64 * cell_px,
                        cell_px
                    );
                }
                start = end;
            }
        }
        if k + 1 == maps.len() {
            let to_px = |p: &Vec2| (x0 + (p.x - map.origin.x) * scale, y0 + panel_h - (p.y - map.origin.y) * scale);
            if path.len() >= 2 {
                out.push_str(r##"<polyline fill="none" stroke="#1f77b4" stroke-width="1.5" points=""##);
                for p in path {
                    let (x, y) = to_px(p);
                    let _ = write!(out, "{x:.1},{y:.1} ");
                }
                out.push_str(r#""/>"#);
            }
            for p in replans {
                let (x, y) = to_px(p);
                let _ = write!(out, r##"<circle cx="{x:.1}" cy="{y:.1}" r="2" fill="#d62728"/>"##);
            }
        }
    }
    out.push_str("</svg>");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    fn map_at(t_s: f64) -> Arc<KnownMap> {
        let states = [CellState::Free, CellState::Occupied, CellState::Unknown, CellState::Free];
        Arc::new(KnownMap::of_states(Stamp::from_secs_f64(t_s), 2, 0.5, Vec2::ZERO, &states))
    }

    #[test]
    fn snapshots_stay_few_and_spread_over_the_run() {
        let mut snapshots = Snapshots::default();
        for k in 0..100 {
            snapshots.offer(map_at(f64::from(k)));
        }
        let drawn = snapshots.to_draw();
        assert!(drawn.len() <= MAX_SNAPSHOTS + 1, "{}", drawn.len());
        assert!(drawn.len() >= 3);
        assert_eq!(drawn.first().unwrap().stamp, Stamp::from_secs_f64(0.0));
        assert_eq!(drawn.last().unwrap().stamp, Stamp::from_secs_f64(99.0));
        assert!(drawn.windows(2).all(|w| w[0].stamp < w[1].stamp));
    }

    #[test]
    fn the_svg_draws_known_cells_and_the_path() {
        let maps = [map_at(0.0), map_at(5.0)];
        let svg = svg(&maps, &[Vec2::new(0.1, 0.1), Vec2::new(0.9, 0.9)], &[Vec2::new(0.5, 0.5)]);
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
        assert_eq!(svg.matches("<polyline").count(), 1);
        assert_eq!(svg.matches("<circle").count(), 1);
        assert!(svg.contains("75% known"));
        assert_eq!(map_at(0.0).bytes(), vec![0, 100, 255, 0]);
        assert!(super::svg(&[], &[], &[]).is_empty());
    }
}
