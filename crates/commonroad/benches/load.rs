//! Benchmarks of scenario loading on the largest reference file (`ZAM_Tjunction-1_42_T-1.xml`,
//! 317 kB): parsing the text already in memory, and reading the file from disk. Prints a skip
//! line and measures nothing when the shared data folder is absent.

use std::hint::black_box;

use common::testdata::data_path;
use commonroad::{load_scenario, parse_scenario};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench_load(c: &mut Criterion) {
    let Some(path) = data_path("commonroad/ZAM_Tjunction-1_42_T-1.xml") else { return };
    let text = std::fs::read_to_string(&path).expect("the reference file is readable");
    c.bench_function("commonroad/parse/tjunction", |b| {
        b.iter(|| black_box(parse_scenario(black_box(&text), "ZAM_Tjunction-1_42_T-1.xml").expect("loads")));
    });
    c.bench_function("commonroad/load/tjunction", |b| {
        b.iter(|| black_box(load_scenario(black_box(&path)).expect("loads")));
    });
}

criterion_group!(benches, bench_load);
criterion_main!(benches);
