//! Unit tests of the occupancy mapper: the inverse sensor model's edge cases (a hit at range 0,
//! a beam along a grid line, ranges beyond the grid, a sensor outside it), the validation
//! errors, the exports and the start-area seeding. The properties are in
//! `tests/mapping_props.rs`.

use super::*;
use common::time::Stamp;

/// A 10 x 6 grid of 0.5 m cells with its corner at (-1, -1).
fn geometry() -> GridGeometry {
    GridGeometry { columns: 10, rows: 6, cell_size_m: 0.5, origin: Vec2::new(-1.0, -1.0) }
}

fn mapper(model: InverseSensorModel) -> OccupancyMapper {
    OccupancyMapper::new(geometry(), model).expect("valid configuration")
}

/// A scan of one beam straight ahead.
fn one_beam(range_m: Option<f64>, max_range_m: f64) -> RangeScan {
    RangeScan { stamp: Stamp::ZERO, angle_min_rad: 0.0, angle_increment_rad: 0.1, max_range_m, ranges_m: vec![range_m] }
}

/// The cells in each state after integrating `scan` at `pose` into an empty map, as
/// (free, occupied) lists of (column, row).
fn check(scan: &RangeScan, pose: Pose2, free: &[(usize, usize)], occupied: &[(usize, usize)]) {
    check_with(exact(), scan, pose, free, occupied);
}

/// The default model without a range tolerance, for noise-free scans.
fn exact() -> InverseSensorModel {
    InverseSensorModel { range_tolerance_m: 0.0, ..InverseSensorModel::default() }
}

fn check_with(
    model: InverseSensorModel,
    scan: &RangeScan,
    pose: Pose2,
    free: &[(usize, usize)],
    occupied: &[(usize, usize)],
) {
    let mut map = mapper(model);
    let changes = map.integrate(scan, pose).expect("a valid scan");
    let cells_in = |wanted: CellState| -> Vec<(usize, usize)> {
        changes.iter().filter(|change| change.2 == wanted).map(|&(column, row, _)| (column, row)).collect()
    };
    let mut expected_free = free.to_vec();
    let mut expected_occupied = occupied.to_vec();
    expected_free.sort_by_key(|&(column, row)| (row, column));
    expected_occupied.sort_by_key(|&(column, row)| (row, column));
    assert_eq!(cells_in(CellState::Free), expected_free, "free");
    assert_eq!(cells_in(CellState::Occupied), expected_occupied, "occupied");
}

#[test]
fn a_hit_marks_the_cells_before_it_free_and_its_cell_occupied() {
    // From the centre of cell (1, 1) along row 1: the return at 1.25 m is the face of column 4.
    let pose = Pose2::new(-0.25, -0.25, 0.0);
    check(&one_beam(Some(1.25), 10.0), pose, &[(1, 1), (2, 1), (3, 1)], &[(4, 1)]);
    // Inside column 4 (not on a boundary): the same cells.
    check(&one_beam(Some(1.4), 10.0), pose, &[(1, 1), (2, 1), (3, 1)], &[(4, 1)]);
    // A hair short of the face (rounding of an exact cast): still the wall.
    check(&one_beam(Some(1.25 - 1e-12), 10.0), pose, &[(1, 1), (2, 1), (3, 1)], &[(4, 1)]);
}

#[test]
fn a_hit_at_range_zero_occupies_the_sensors_cell() {
    check(&one_beam(Some(0.0), 10.0), Pose2::new(-0.25, -0.25, 0.0), &[], &[(1, 1)]);
    // A sensor on the face between columns 1 and 2 looking back into column 1: column 2 is
    // behind the sensor and is not seen.
    check(&one_beam(Some(0.0), 10.0), Pose2::new(0.0, -0.25, std::f64::consts::PI), &[], &[(1, 1)]);
}

#[test]
fn a_beam_along_a_grid_line_belongs_to_the_row_above_it() {
    // y = -0.5 is the bottom of row 1.
    check(&one_beam(Some(1.0), 10.0), Pose2::new(-1.0, -0.5, 0.0), &[(0, 1), (1, 1)], &[(2, 1)]);
    // A beam without a return along the same line, to 1.2 m: cells entered before 1.2 m.
    check(&one_beam(None, 1.2), Pose2::new(-1.0, -0.5, 0.0), &[(0, 1), (1, 1), (2, 1)], &[]);
}

#[test]
fn ranges_beyond_the_grid_see_free_space_to_its_edge() {
    // The grid ends at x = 4: a return at 7 m is outside, every crossed cell is free.
    let row: Vec<(usize, usize)> = (0..10).map(|column| (column, 2)).collect();
    check(&one_beam(Some(7.0), 10.0), Pose2::new(-1.0, 0.25, 0.0), &row, &[]);
    // A return exactly at the far edge: the wall is outside the grid.
    check(&one_beam(Some(5.0), 10.0), Pose2::new(-1.0, 0.25, 0.0), &row, &[]);
    // No return, maximum range far beyond the grid.
    check(&one_beam(None, 30.0), Pose2::new(-1.0, 0.25, 0.0), &row, &[]);
    // From outside the grid: the beam sees the cells after it enters; a return before the grid
    // sees nothing.
    check(&one_beam(Some(3.75), 10.0), Pose2::new(-3.0, 0.25, 0.0), &[(0, 2), (1, 2), (2, 2)], &[(3, 2)]);
    check(&one_beam(Some(1.0), 10.0), Pose2::new(-3.0, 0.25, 0.0), &[], &[]);
    // A return exactly at the grid's near edge: the first cell is the wall.
    check(&one_beam(Some(2.0), 10.0), Pose2::new(-3.0, 0.25, 0.0), &[], &[(0, 2)]);
}

#[test]
fn the_range_tolerance_absorbs_noise_at_a_wall_face() {
    let model = InverseSensorModel::default();
    assert_eq!(model.range_tolerance_m, 0.05);
    let pose = Pose2::new(-0.25, -0.25, 0.0);
    // The wall's face is at 1.25 m; readings 3 cm short or long still mark column 4.
    for range_m in [1.22, 1.25, 1.28] {
        check_with(model, &one_beam(Some(range_m), 10.0), pose, &[(1, 1), (2, 1), (3, 1)], &[(4, 1)]);
    }
    // Without the tolerance the short reading marks the free cell before the wall.
    check(&one_beam(Some(1.22), 10.0), pose, &[(1, 1), (2, 1)], &[(3, 1)]);
    // A reading at 0.73 m: the hit is placed at 0.78 m (column 3) and free evidence stops at
    // 0.68 m, so column 3 (entered at 0.75 m) is only hit.
    check_with(model, &one_beam(Some(0.73), 10.0), pose, &[(1, 1), (2, 1)], &[(3, 1)]);
}

#[test]
fn hit_thickness_occupies_cells_behind_the_return() {
    let thick = InverseSensorModel { hit_thickness_m: 0.6, ..exact() };
    let pose = Pose2::new(-0.25, -0.25, 0.0);
    // Return at 1.25 m (face of column 4); within 0.6 m behind it the beam enters column 5.
    check_with(thick, &one_beam(Some(1.25), 10.0), pose, &[(1, 1), (2, 1), (3, 1)], &[(4, 1), (5, 1)]);
}

#[test]
fn a_cell_hit_and_seen_through_in_one_scan_counts_as_hit() {
    // Two beams from (0.1, 0.1) in cell (2, 2): one ends inside cell (4, 2), the other passes
    // through it at a lower angle to a farther cell.
    let scan = RangeScan {
        stamp: Stamp::ZERO,
        angle_min_rad: 0.0,
        angle_increment_rad: 0.01,
        max_range_m: 10.0,
        ranges_m: vec![Some(1.05), Some(2.0)],
    };
    let mut map = mapper(InverseSensorModel::default());
    map.integrate(&scan, Pose2::new(0.1, 0.1, 0.0)).expect("a valid scan");
    assert_eq!(map.state(4, 2), CellState::Occupied);
    assert_eq!(map.log_odds(4, 2), InverseSensorModel::default().hit_log_odds);
    assert_eq!(map.log_odds(2, 2), InverseSensorModel::default().free_log_odds, "one update per scan");
}

#[test]
fn evidence_accumulates_and_stays_clamped() {
    let model = InverseSensorModel::default();
    let mut map = mapper(model);
    let pose = Pose2::new(-0.25, -0.25, 0.0);
    let first = map.integrate(&one_beam(Some(1.25), 10.0), pose).expect("valid");
    assert_eq!(
        first,
        vec![(1, 1, CellState::Free), (2, 1, CellState::Free), (3, 1, CellState::Free), (4, 1, CellState::Occupied)]
    );
    for _ in 0..20 {
        assert_eq!(map.integrate(&one_beam(Some(1.25), 10.0), pose).expect("valid"), Vec::new());
    }
    assert_eq!(map.log_odds(4, 1), model.max_log_odds);
    assert_eq!(map.log_odds(1, 1), model.min_log_odds);
    assert!((map.probability(4, 1) - 1.0 / (1.0 + (-3.5f64).exp())).abs() < 1e-12);
    assert_eq!(map.probability(9, 5), 0.5);
    assert_eq!(map.probability(99, 0), 0.5);
    // The wall moves away: column 4 is seen through until it turns free.
    let mut changes = Vec::new();
    for _ in 0..20 {
        changes.extend(map.integrate(&one_beam(Some(2.25), 10.0), pose).expect("valid"));
    }
    assert_eq!(
        changes,
        vec![(5, 1, CellState::Free), (6, 1, CellState::Occupied), (4, 1, CellState::Unknown), (4, 1, CellState::Free)]
    );
}

#[test]
fn bad_scans_are_rejected_without_changes() {
    let mut map = mapper(InverseSensorModel::default());
    let pose = Pose2::new(-0.25, -0.25, 0.0);
    map.integrate(&one_beam(Some(1.25), 10.0), pose).expect("valid");
    let before = map.clone();
    let check = |map: &mut OccupancyMapper, scan: RangeScan, pose: Pose2, message: &str| {
        let error = map.integrate(&scan, pose).expect_err("an invalid scan");
        assert_eq!(error.to_string(), message);
    };
    check(
        &mut map,
        one_beam(Some(1.0), 10.0),
        Pose2 { x_m: f64::NAN, ..pose },
        &format!("scan rejected: sensor pose {:?} is not finite", Pose2 { x_m: f64::NAN, ..pose }),
    );
    check(&mut map, one_beam(Some(f64::NAN), 10.0), pose, "scan rejected: beam 0 has range NaN m, outside [0, 10]");
    check(&mut map, one_beam(Some(-0.1), 10.0), pose, "scan rejected: beam 0 has range -0.1 m, outside [0, 10]");
    check(&mut map, one_beam(Some(10.5), 10.0), pose, "scan rejected: beam 0 has range 10.5 m, outside [0, 10]");
    check(
        &mut map,
        one_beam(None, f64::INFINITY),
        pose,
        "scan rejected: max_range_m must be positive and finite, got inf",
    );
    check(&mut map, one_beam(None, 0.0), pose, "scan rejected: max_range_m must be positive and finite, got 0");
    let mut bad_angle = one_beam(None, 10.0);
    bad_angle.ranges_m = vec![Some(1.0), None];
    bad_angle.angle_min_rad = 1e308;
    bad_angle.angle_increment_rad = 1e308;
    check(&mut map, bad_angle, pose, "scan rejected: beam 1 has a non-finite angle");
    assert_eq!(map.log_odds_cells(), before.log_odds_cells());
    assert_eq!(map.states(), before.states());
}

#[test]
fn configuration_errors_name_the_field() {
    let check = |geometry: GridGeometry, model: InverseSensorModel, field: &str, message: &str| {
        let error = OccupancyMapper::new(geometry, model).expect_err("an invalid configuration");
        assert_eq!((error.field(), error.to_string().as_str()), (field, message));
    };
    let (g, m) = (geometry(), InverseSensorModel::default());
    check(GridGeometry { columns: 0, ..g }, m, "columns", "mapping.columns: must be at least 1, got 0");
    check(GridGeometry { cell_size_m: -1.0, ..g }, m, "cell_size_m", "mapping.cell_size_m: must be positive, got -1");
    check(
        GridGeometry { origin: Vec2::new(0.0, f64::NAN), ..g },
        m,
        "origin.y",
        "mapping.origin.y: must be finite, got NaN",
    );
    check(
        GridGeometry { columns: 1 << 20, rows: 1 << 20, ..g },
        m,
        "rows",
        "mapping.rows: must be such that columns * rows < 2^32, got 1048576",
    );
    check(
        g,
        InverseSensorModel { hit_log_odds: 0.0, ..m },
        "hit_log_odds",
        "mapping.hit_log_odds: must be positive, got 0",
    );
    check(
        g,
        InverseSensorModel { free_log_odds: 0.1, ..m },
        "free_log_odds",
        "mapping.free_log_odds: must be negative, got 0.1",
    );
    check(
        g,
        InverseSensorModel { max_log_odds: f64::INFINITY, ..m },
        "max_log_odds",
        "mapping.max_log_odds: must be finite, got inf",
    );
    check(
        g,
        InverseSensorModel { min_log_odds: -0.2, ..m },
        "min_log_odds",
        "mapping.min_log_odds: must be below free_below_log_odds, got -0.2",
    );
    check(
        g,
        InverseSensorModel { occupied_above_log_odds: 4.0, ..m },
        "max_log_odds",
        "mapping.max_log_odds: must be above occupied_above_log_odds, got 3.5",
    );
    check(
        g,
        InverseSensorModel { free_below_log_odds: 0.1, ..m },
        "free_below_log_odds",
        "mapping.free_below_log_odds: must be <= 0 (the prior is unknown), got 0.1",
    );
    check(
        g,
        InverseSensorModel { hit_thickness_m: -0.1, ..m },
        "hit_thickness_m",
        "mapping.hit_thickness_m: must be >= 0, got -0.1",
    );
}

#[test]
fn exports_use_the_ros_convention() {
    let mut map = mapper(InverseSensorModel::default());
    map.integrate(&one_beam(Some(1.25), 10.0), Pose2::new(-0.25, -0.25, 0.0)).expect("valid");
    let values = map.ros_occupancy();
    assert_eq!(values.len(), 60);
    assert_eq!(&values[10..16], &[-1, 0, 0, 0, 100, -1]);
    assert!(values[..10].iter().chain(&values[16..]).all(|&v| v == ros_value::UNKNOWN));
    let optimistic = map.to_occupancy_grid(UnknownAs::Free);
    let cautious = map.to_occupancy_grid(UnknownAs::Occupied);
    assert_eq!(GridGeometry::of(&optimistic), geometry());
    assert_eq!(optimistic.cells().iter().filter(|&&o| o).count(), 1);
    assert_eq!(cautious.cells().iter().filter(|&&o| !o).count(), 3);
    assert!(optimistic.is_occupied(4, 1) && cautious.is_occupied(4, 1) && !cautious.is_occupied(2, 1));
}

#[test]
fn seeding_frees_the_cells_under_the_car() {
    let mut map = mapper(InverseSensorModel::default());
    // A 1.2 x 0.6 m box centred at (0.5, 0): x in [-0.1, 1.1], y in [-0.3, 0.3], over the cell
    // centres x in {0.25, 0.75} (columns 2 and 3) and y in {-0.25, 0.25} (rows 1 and 2).
    let footprint = OrientedBox::new(Vec2::new(0.5, 0.0), 0.0, 1.2, 0.6);
    let changes = map.seed_free(&footprint);
    let expected: Vec<CellChange> =
        [1, 2].iter().flat_map(|&row| (2..4).map(move |column| (column, row, CellState::Free))).collect();
    assert_eq!(changes, expected);
    assert_eq!(map.log_odds(3, 1), InverseSensorModel::default().min_log_odds);
    assert_eq!(map.seed_free(&footprint), Vec::new());
    // Outside the grid or not finite: nothing.
    assert_eq!(map.seed_free(&OrientedBox::new(Vec2::new(50.0, 0.0), 0.3, 2.0, 1.0)), Vec::new());
    assert_eq!(map.seed_free(&OrientedBox::new(Vec2::new(f64::NAN, 0.0), 0.3, 2.0, 1.0)), Vec::new());
}

#[test]
fn the_model_deserialises_with_defaults_and_rejects_unknown_fields() {
    let model: InverseSensorModel =
        serde_json::from_str(r#"{"range_tolerance_m": 0.0, "hit_log_odds": 1.2}"#).expect("valid JSON");
    assert_eq!(
        model,
        InverseSensorModel { range_tolerance_m: 0.0, hit_log_odds: 1.2, ..InverseSensorModel::default() }
    );
    assert!(serde_json::from_str::<InverseSensorModel>(r#"{"hit": 1.2}"#).is_err());
}
