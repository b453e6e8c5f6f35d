//! Sort-first on one device (`distributed::sort_first`), under validation: the ranks' shares
//! of every iteration gathered by rank 0 against the single renderer, bit for bit, at 1, 2 and
//! 4 ranks with the cuts moving; the `gather` stage against its reference; the refusals.

mod common;

use common::{assert_validation_clean, gpu};
use frameless::data::camera::Camera;
use frameless::data::transfer::TransferFunction;
use frameless::data::volume::procedural;
use frameless::distributed::sort_first::{display_rank, message, sample_rank, Balance, InProcess};
use frameless::frameless::reconstruct::Filter;
use frameless::frameless::sample::Distribution;
use frameless::frameless::{FramelessRenderer, FramelessSettings};
use frameless::reference;

fn settings(filter: Filter, depth: u32, half: bool) -> FramelessSettings {
    FramelessSettings::default().with(|c| {
        (c.image.width, c.image.height) = (48, 40);
        c.sampler.distribution = Distribution::Coherent;
        c.sampler.leaves = 64;
        c.sampler.ratio = 0.2;
        c.sampler.depth = depth;
        c.sampler.half_colour = half;
        c.reconstruction.filter = filter;
        c.sampler.check_every = 4;
    })
}

/// A camera that orbits for the first iterations, then stands still.
fn camera_at(i: u32) -> Camera {
    Camera::orbit(30.0 + 4.0 * i.min(6) as f64, 20.0, 1.7, 40.0)
}

/// The single renderer and sort-first at 1, 2 and 4 ranks (the cuts moved every 3
/// iterations), iteration by iteration: rank 0's image and tree are the single renderer's,
/// bit for bit, for several filters, depths and colour formats.
#[test]
fn sort_first_shows_the_single_renderers_image_bit_for_bit() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let volume = procedural("bucky", Some(48)).unwrap();
    for (filter, depth, half) in [(Filter::AdaptiveGauss, 1, false), (Filter::PullPush, 1, true), (Filter::Age { k: 3 }, 4, false)] {
        let s = settings(filter, depth, half);
        let mut single = FramelessRenderer::new(ctx, volume.clone(), &tf, s.clone()).unwrap();
        let mut runs: Vec<InProcess> = [1, 2, 4].iter().map(|&ranks| InProcess::new(ctx, &volume, &tf, &s, ranks, 3).unwrap()).collect();
        let mut moved = vec![false; runs.len()];
        for i in 0..14 {
            let camera = camera_at(i);
            single.iterate(&camera).unwrap();
            let expected = single.image().unwrap();
            let tree = single.tree().unwrap();
            for (k, run) in runs.iter_mut().enumerate() {
                let before = run.balance().cuts().to_vec();
                let done = run.iterate(&camera).unwrap();
                let (times, ranks) = (done.image, done.ranks);
                moved[k] |= run.balance().cuts() != before;
                assert!(times.ms("gather") >= 0.0 && times.ms("reconstruct") >= 0.0);
                assert_eq!(ranks.iter().map(|r| r.leaves).sum::<u32>(), 64);
                // A sample is stored unless another of its iteration took its pixel first.
                assert!(ranks.iter().map(|r| r.samples).sum::<u32>() <= s.samples_per_iteration());
                let image = run.display().image().unwrap();
                assert!(image.iter().flatten().all(|v| v.is_finite()));
                let differing = image.iter().zip(&expected).filter(|(a, b)| a.map(f32::to_bits) != b.map(f32::to_bits)).count();
                assert_eq!(differing, 0, "{filter:?} depth {depth}, {} ranks, iteration {i}: {differing} pixels differ from the single renderer's", ranks.len());
                assert_eq!(run.display().tree().unwrap(), tree, "{filter:?}, {} ranks, iteration {i}: the tree", ranks.len());
            }
        }
        assert!(moved[1] && moved[2], "{filter:?}: the cuts never moved");
    }
    assert_validation_clean(ctx);
}

/// The `gather` stage against its reference, exactly: rank 0's deep buffer after its own
/// samples, the other ranks' listed samples written in by the CPU reference, is what its
/// deep buffer holds after `finish_share` (f32 and f16 colours, depth 1 and 4).
#[test]
fn the_gather_stage_matches_its_reference() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let volume = procedural("bucky", Some(48)).unwrap();
    for (depth, half) in [(1, false), (4, false), (4, true)] {
        let s = settings(Filter::Raw, depth, half);
        let mut renderers: Vec<FramelessRenderer> = (0..2).map(|_| FramelessRenderer::new_shared(ctx, volume.clone(), &tf, s.clone()).unwrap()).collect();
        let balance = Balance::new(2, 64, 0).unwrap();
        for i in 0..4 {
            let camera = camera_at(i);
            let m = message(&renderers[0], &balance).unwrap();
            let mine = sample_rank(&mut renderers[0], &balance, &m, 0, &camera).unwrap();
            let theirs = sample_rank(&mut renderers[1], &balance, &m, 1, &camera).unwrap();
            renderers[1].skip_image().unwrap();
            assert!(!theirs.listed.is_empty());
            let display = &mut renderers[0];
            let (mut colour, mut meta, mut ring) = (display.deep_colour().unwrap(), display.deep_meta().unwrap(), display.deep_ring().unwrap());
            let pixels = 48 * 40;
            reference::gather::gather(&mut colour, &mut meta, &mut ring, depth, pixels, &theirs.listed, half);
            display_rank(display, &theirs.listed, &[&mine.leaf_state, &theirs.leaf_state], &[&mine.leaf_samples, &theirs.leaf_samples]).unwrap();
            assert_eq!(display.deep_meta().unwrap(), meta, "depth {depth}, iteration {i}: meta");
            assert_eq!(display.deep_colour().unwrap().iter().map(|c| c.map(f32::to_bits)).collect::<Vec<_>>(), colour.iter().map(|c| c.map(f32::to_bits)).collect::<Vec<_>>(), "depth {depth}, iteration {i}: colours");
            if depth > 1 {
                assert_eq!(display.deep_ring().unwrap(), ring, "iteration {i}: rings");
            }
        }
    }
    assert_validation_clean(ctx);
}

/// What would make a rank's samples differ from the single renderer's is refused, with a
/// reason, before anything runs; a renderer not made for sort-first takes no share, and a
/// rank's renderer takes its halves only in their order.
#[test]
fn sort_first_refuses_what_it_cannot_share() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let volume = procedural("bucky", Some(32)).unwrap();
    let base = settings(Filter::Raw, 1, false);
    let refused = [
        base.clone().with(|c| c.sampler.distribution = Distribution::Random),
        base.clone().with(|c| c.sampler.reproject = true),
        base.clone().with(|c| c.sampler.budget_ms = 5.0),
        base.clone().with(|c| c.sampler.model_lanes = 32),
    ];
    for s in refused {
        let error = FramelessRenderer::new_shared(ctx, volume.clone(), &tf, s).err().expect("refused").to_string();
        assert!(error.contains("sort-first does not take"), "{error}");
    }
    let mut plain = FramelessRenderer::new(ctx, volume.clone(), &tf, base.clone()).unwrap();
    assert!(plain.sample_share(&camera_at(0), &[1; 64]).is_err());
    // A rank's renderer iterates only by its share; the halves in their order.
    let mut rank = FramelessRenderer::new_shared(ctx, volume.clone(), &tf, base.clone()).unwrap();
    assert!(rank.iterate(&camera_at(0)).is_err() && rank.skip_image().is_err() && rank.finish_share(&[], &[0; 64], &[0; 64]).is_err());
    assert!(rank.sample_share(&camera_at(0), &[1; 63]).is_err(), "a mark a leaf");
    rank.sample_share(&camera_at(0), &[1; 64]).unwrap();
    assert!(rank.sample_share(&camera_at(0), &[1; 64]).is_err(), "an iteration begun and not finished");
    rank.skip_image().unwrap();
    // More samples than its list holds: refused, not written past it.
    rank.set_samples(base.samples_per_iteration() + 1);
    assert!(rank.sample_share(&camera_at(1), &[1; 64]).is_err());
    assert!(InProcess::new(ctx, &volume, &tf, &base, 65, 1).is_err(), "more ranks than leaves");
    assert_validation_clean(ctx);
}
