//! The clustering demonstration as a regression test: on the seeded four-way intersection the
//! offline clustering finds the 12 maneuvers, and online matching names the right maneuver for
//! most test trajectories by the time they are closest to the intersection's centre.

use prediction::clustering::{ClusteringConfig, MatcherConfig, PrototypeMatcher, cluster_trajectories};
use prediction::synthetic::{MANEUVERS, intersection_trajectories, online_accuracy};

#[test]
fn twelve_maneuvers_are_found_and_predicted_before_the_centre() {
    let train = intersection_trajectories(7, 10, 0.2).unwrap();
    let test = intersection_trajectories(8, 5, 0.2).unwrap();
    let trajectories: Vec<_> = train.iter().map(|t| t.points.clone()).collect();
    let clustering = cluster_trajectories(&trajectories, &ClusteringConfig::default()).unwrap();
    assert_eq!(clustering.clusters.len(), MANEUVERS);
    // Every cluster is pure and holds one maneuver's 10 trajectories.
    let mut labels = Vec::new();
    for cluster in &clustering.clusters {
        let label = train[cluster.members[0]].label;
        assert!(cluster.members.iter().all(|m| train[*m].label == label));
        assert_eq!(cluster.members.len(), 10);
        labels.push(label);
    }
    assert!(clustering.next_merge_distance_m > 3.0 * ClusteringConfig::default().merge_threshold_m);
    let mut matcher = PrototypeMatcher::new(&clustering, MatcherConfig::default());
    let accuracy = online_accuracy(&mut matcher, &labels, &test);
    println!("{accuracy:?}");
    // Measured: 0.917 at the centre (60 test trajectories), 0.967 at half, 1.0 from 60% on.
    assert!(accuracy.at_centre >= 0.9, "{accuracy:?}");
    assert!(accuracy.by_fraction[4].1 >= 0.95, "{accuracy:?}");
    assert!(accuracy.by_fraction[9].1 == 1.0);
}
