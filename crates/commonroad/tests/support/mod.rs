//! Wiring for the hand-built lanelet networks of the route tests (`route.rs`,
//! `route_search.rs`): successor links, same-direction neighbours and the on-ramp's topology.

use commonroad::{Adjacent, Lanelet};

/// The lanelet `id` of the network.
pub fn get(lanelets: &mut [Lanelet], id: u64) -> &mut Lanelet {
    lanelets.iter_mut().find(|l| l.id == id).expect("a lanelet of the network")
}

/// `to` succeeds `from`.
pub fn link(lanelets: &mut [Lanelet], from: u64, to: u64) {
    get(lanelets, from).successors.push(to);
    get(lanelets, to).predecessors.push(from);
}

/// `left` and `right` are neighbours driven the same way.
pub fn side_by_side(lanelets: &mut [Lanelet], left: u64, right: u64) {
    get(lanelets, right).adjacent_left = Some(Adjacent { id: left, same_direction: true });
    get(lanelets, left).adjacent_right = Some(Adjacent { id: right, same_direction: true });
}

/// The on-ramp's topology on lanelets 1..=5: main lane 1 -> 2 -> 5, the ramp 3 -> 4 beside 1
/// and 2, and 4 with no successor (the ramp ends).
pub fn wire_on_ramp(lanelets: &mut [Lanelet]) {
    link(lanelets, 1, 2);
    link(lanelets, 2, 5);
    link(lanelets, 3, 4);
    side_by_side(lanelets, 1, 3);
    side_by_side(lanelets, 2, 4);
}
