//! The counter gate (`frameless::app::counters`): the sampler's deterministic counts on
//! fixed, seeded scenes against the checked-in baseline (`tests/counters/baseline.json`,
//! written by `frameless counters --record`), and a swapped layout that the gate must catch.

mod common;

use common::{assert_validation_clean, gpu};
use frameless::data::settings::Distribution;
use frameless::app::counters::{self, Baseline};

fn baseline() -> Baseline {
    serde_json::from_str(include_str!("counters/baseline.json")).expect("tests/counters/baseline.json is a counter baseline")
}

#[test]
fn the_counts_hold_the_baseline() {
    let (_guard, ctx) = gpu();
    let then = baseline();
    let tolerance = counters::tolerance(&then, ctx);
    let now = counters::record(ctx).unwrap();
    assert_eq!((now.lanes, now.iterations), (then.lanes, then.iterations), "the gate's width and iterations changed: `frameless counters --record`");
    assert_eq!(now.scenes.keys().collect::<Vec<_>>(), then.scenes.keys().collect::<Vec<_>>(), "the gate's scenes changed: `frameless counters --record`");
    let moved: Vec<String> = now.scenes.iter().flat_map(|(name, counts)| counters::moved(name, &then.scenes[name], counts, tolerance)).collect();
    assert!(moved.is_empty(), "counts moved past the tolerance ({tolerance}) on {}: {moved:#?}\nIf the change is meant, `frameless counters --record` writes the baseline again.", ctx.info().name);
    assert_validation_clean(ctx);
}

/// A real loss: the coherent scene sampled with the random layout instead. Its warps march
/// rays from all over the image, and the gate fails on the warp iterations.
#[test]
fn the_gate_fails_when_the_coherent_layout_is_swapped_for_random() {
    let (_guard, ctx) = gpu();
    let then = baseline();
    let mut scene = counters::scenes().into_iter().find(|s| s.name == "bucky coherent").unwrap();
    scene.settings.sampler.distribution = Distribution::Random;
    let swapped = counters::count(ctx, &scene).unwrap();
    let moved = counters::moved(scene.name, &then.scenes[scene.name], &swapped, counters::OTHER_DEVICE_TOLERANCE);
    assert!(moved.iter().any(|line| line.contains("warp_iterations")), "the swapped layout passed the gate: {moved:?}");
    assert_validation_clean(ctx);
}
