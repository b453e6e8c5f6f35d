//! The `sort` stage against the CPU's stable sort: all three paths, sizes 1 .. 2^20, adversarial
//! inputs and the special floats, exact match of keys and values (so stability is checked).

mod common;

use common::{assert_validation_clean, gpu};
use frameless::gpu::{Context, Recorder};
use frameless::reference::sort::{ordered_key, sort_pairs};
use frameless::frameless::sort::{RadixSort, SortBuffers, SortPath, RANK_LIMIT, RANK_MAX};

fn gpu_sort(ctx: &Context, sort: &RadixSort, keys: &[u32], path: SortPath) -> (Vec<u32>, Vec<u32>) {
    let count = keys.len() as u32;
    let buffers = SortBuffers::new(ctx, "test_sort", count).unwrap();
    let values: Vec<u32> = (0..count).collect();
    buffers.keys.upload(ctx, bytemuck::cast_slice(keys)).unwrap();
    buffers.values.upload(ctx, bytemuck::cast_slice(&values)).unwrap();
    let mut recorder = Recorder::new(ctx, "sort test").unwrap();
    recorder.scope("sort", |r| sort.record(r, &buffers, count, path));
    let times = recorder.submit().unwrap();
    assert!(count <= 1 || times.ms("sort") > 0.0);
    let keys_out: Vec<u32> = bytemuck::pod_collect_to_vec(&buffers.keys.download(ctx).unwrap()[..keys.len() * 4]);
    let values_out: Vec<u32> = bytemuck::pod_collect_to_vec(&buffers.values.download(ctx).unwrap()[..keys.len() * 4]);
    (keys_out, values_out)
}

fn check(ctx: &Context, sort: &RadixSort, label: &str, keys: &[u32]) {
    let values: Vec<u32> = (0..keys.len() as u32).collect();
    let expected = sort_pairs(keys, &values);
    let paths: &[SortPath] = if keys.len() as u32 <= RANK_LIMIT / 2 { &[SortPath::Rank, SortPath::Radix] } else { &[SortPath::Radix] };
    for &path in paths {
        let got = gpu_sort(ctx, sort, keys, path);
        assert!(got == expected, "{label} ({} pairs, {path:?}): GPU order differs from the stable CPU sort", keys.len());
    }
}

/// xorshift, for seeded inputs.
fn random_keys(count: usize, seed: u32, modulus: u32) -> Vec<u32> {
    let mut state = seed.max(1);
    (0..count)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            if modulus == 0 { state } else { state % modulus }
        })
        .collect()
}

#[test]
fn sizes_from_one_to_a_million() {
    let (_guard, ctx) = gpu();
    let sort = RadixSort::new(ctx).unwrap();
    for (i, &n) in [1usize, 2, 3, 7, 8, 9, 127, 128, 129, 1000, 1023, 1024, 1025, 4097, 16384, 16385, 100_000, 1 << 20].iter().enumerate() {
        check(ctx, &sort, "random", &random_keys(n, 17 + i as u32, 0));
    }
    assert_validation_clean(ctx);
}

#[test]
fn adversarial_inputs() {
    let (_guard, ctx) = gpu();
    let sort = RadixSort::new(ctx).unwrap();
    for n in [1000usize, 70_000] {
        check(ctx, &sort, "all equal", &vec![0xDEAD_BEEF; n]);
        check(ctx, &sort, "sorted", &(0..n as u32).collect::<Vec<_>>());
        check(ctx, &sort, "reversed", &(0..n as u32).rev().collect::<Vec<_>>());
        check(ctx, &sort, "few distinct", &random_keys(n, 99, 3).iter().map(|k| k << 24).collect::<Vec<_>>());
        check(ctx, &sort, "one digit differs", &random_keys(n, 5, 256).iter().map(|k| k << 8 | 0xFF0000FF).collect::<Vec<_>>());
        check(ctx, &sort, "extremes", &random_keys(n, 7, 2).iter().map(|&k| if k == 0 { 0 } else { u32::MAX }).collect::<Vec<_>>());
    }
    assert_validation_clean(ctx);
}

#[test]
fn special_floats_sort_in_float_order_and_nan_deterministically() {
    let (_guard, ctx) = gpu();
    let sort = RadixSort::new(ctx).unwrap();
    let specials = [
        f32::NEG_INFINITY, -f32::MAX, -1.5, -f32::MIN_POSITIVE, -1e-45, -0.0, 0.0, 1e-45, f32::MIN_POSITIVE, 0.75, 1.0, f32::MAX, f32::INFINITY,
    ];
    // The map preserves order.
    for pair in specials.windows(2) {
        assert!(ordered_key(pair[0]) < ordered_key(pair[1]), "{} vs {}", pair[0], pair[1]);
    }
    assert!(ordered_key(f32::NAN) > ordered_key(f32::INFINITY));
    assert!(ordered_key(-f32::NAN) < ordered_key(f32::NEG_INFINITY));
    let floats: Vec<f32> = (0..5000).map(|i| if i % 17 == 0 { f32::NAN } else { specials[(i * 7) % specials.len()] }).collect();
    let keys: Vec<u32> = floats.iter().map(|&f| ordered_key(f)).collect();
    check(ctx, &sort, "special floats", &keys);
    let (sorted_keys, _) = gpu_sort(ctx, &sort, &keys, SortPath::Auto);
    let first_nan = sorted_keys.iter().position(|&k| k == ordered_key(f32::NAN)).unwrap();
    assert!(sorted_keys[..first_nan].iter().all(|&k| k <= ordered_key(f32::INFINITY)));
    assert!(sorted_keys[first_nan..].iter().all(|&k| k == ordered_key(f32::NAN)));
    assert_validation_clean(ctx);
}

/// The kernels a sort of `count` pairs by `path` dispatches, and its time on the GPU clock.
fn dispatched(ctx: &Context, sort: &RadixSort, count: u32, path: SortPath) -> (Vec<String>, f64) {
    let buffers = SortBuffers::new(ctx, "test_sort", count).unwrap();
    buffers.keys.upload(ctx, bytemuck::cast_slice(&random_keys(count as usize, 3, 0))).unwrap();
    let mut recorder = Recorder::new(ctx, "sort path test").unwrap();
    recorder.scope("sort", |r| sort.record(r, &buffers, count, path));
    let times = recorder.submit().unwrap();
    let mut kernels: Vec<String> = times.dispatches.iter().map(|d| d.kernel.clone()).collect();
    kernels.dedup();
    (kernels, times.ms("sort"))
}

#[test]
fn the_automatic_path_counts_few_pairs_and_radix_sorts_more() {
    let (_guard, ctx) = gpu();
    let sort = RadixSort::new(ctx).unwrap();
    assert_eq!(dispatched(ctx, &sort, RANK_MAX, SortPath::Auto).0, ["sort_rank"]);
    assert_eq!(dispatched(ctx, &sort, RANK_MAX + 1, SortPath::Auto).0, ["sort_histogram", "sort_scan", "sort_scatter", "sort_histogram", "sort_scan", "sort_scatter", "sort_histogram", "sort_scan", "sort_scatter", "sort_histogram", "sort_scan", "sort_scatter"]);
    // Above the loop limit's bound the counting sort is not taken even when asked for.
    assert_eq!(dispatched(ctx, &sort, RANK_LIMIT + 1, SortPath::Rank).0[0], "sort_histogram");
    if std::env::var_os("SORT_TIMES").is_some() {
        for n in [256u32, 1024, 2048, 4096, 8192, 16384] {
            let t = |p| (0..5).map(|_| dispatched(ctx, &sort, n, p).1).fold(f64::INFINITY, f64::min);
            eprintln!("{n} pairs: counting {:.3} ms, radix {:.3} ms (min of 5)", t(SortPath::Rank), t(SortPath::Radix));
        }
    }
    assert_validation_clean(ctx);
}
