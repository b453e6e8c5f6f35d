//! The soak (`frameless soak`): the frameless loop run for a long time, by default 10^6
//! iterations of a small image under a moving camera, with the `check` stage verifying the
//! 2-d tree on the device every K iterations, the iteration counter started so that it wraps
//! in the run, and host (RSS) and device memory sampled along the way. What a user running
//! the viewer for hours relies on: nothing grows, nothing breaks, nothing turns NaN.

use crate::app::bench::Progress;
use crate::data::camera::{Camera, Motion};
use crate::frameless::{FramelessRenderer, Health};
use crate::gpu::Context;
use crate::Error;

/// The soak's own defaults, under the scene file and the flags: a small image, a camera that
/// never stops, the tree checked every 1000 iterations, 10^6 iterations.
pub const DEFAULTS: &str = r#"
[image]
width = 64
height = 64
[camera]
motion = "rotate:0.5"
[sampler]
leaves = 256
check_every = 1000
[run]
iterations = 1000000
"#;

/// What a soak found.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SoakReport {
    /// Iterations run.
    pub iterations: u64,
    /// The iteration counter at the start (near 2^32, so it wraps in the run).
    pub first_iteration: u32,
    /// Tree checks run.
    pub checks: u64,
    /// Checks that failed.
    pub checks_failed: u64,
    /// The broken invariant, when a check failed (the run stops there).
    pub failure: Option<String>,
    /// Memory after the warm-up and at the end, MB (RSS of this process; device memory in
    /// this program's live allocations).
    pub rss_mb_start: f64,
    /// See `rss_mb_start`.
    pub rss_mb_end: f64,
    /// The most, MB.
    pub rss_mb_max: f64,
    /// See `rss_mb_start`.
    pub device_mb_start: f64,
    /// See `rss_mb_start`.
    pub device_mb_end: f64,
    /// Iterations before the start figures were taken.
    pub warmup_iterations: u64,
    /// GPU time of all iterations, s, and the wall-clock time, s.
    pub gpu_seconds: f64,
    /// See `gpu_seconds`.
    pub wall_seconds: f64,
    /// NaN or infinite values in the image, deep buffer, gradients and scores at the end.
    pub health: Health,
    /// Validation messages (the layer on).
    pub validation_messages: usize,
}

impl SoakReport {
    /// Growth of the RSS from after the warm-up to the end, percent.
    pub fn rss_growth_percent(&self) -> f64 {
        100.0 * (self.rss_mb_end - self.rss_mb_start) / self.rss_mb_start.max(1e-9)
    }

    /// Every check passed, nothing NaN, no validation message.
    pub fn passed(&self) -> bool {
        self.checks_failed == 0 && self.failure.is_none() && self.health.is_clean() && self.validation_messages == 0
    }
}

/// This process's resident set, MB (Linux: `/proc/self/status`; 0 where it cannot be read).
pub fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kb = status.lines().find_map(|l| l.strip_prefix("VmRSS:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok());
    kb.unwrap_or(0.0) / 1024.0
}

/// Runs `iterations` of `renderer` under `motion` from `camera`, the counter started at
/// `2^32 - iterations / 2` (so it wraps half way). The warm-up figures are taken after
/// `min(1000, iterations / 10)` iterations. A broken tree ends the run and is reported, not
/// returned as an error; any other error is returned.
pub fn soak(ctx: &Context, renderer: &mut FramelessRenderer, camera: &Camera, motion: &Motion, iterations: u64, progress: &mut Progress) -> Result<SoakReport, Error> {
    let first_iteration = 0u32.wrapping_sub((iterations / 2).min(u32::MAX as u64) as u32);
    renderer.set_iteration(first_iteration);
    let warmup = (iterations / 10).min(1000);
    let mb = |bytes: u64| bytes as f64 / 1048576.0;
    let mut report = SoakReport { first_iteration, warmup_iterations: warmup, ..SoakReport::default() };
    let started = std::time::Instant::now();
    let mut seconds = 0.0;
    let sample_every = (iterations / 100).max(1);
    for i in 0..iterations {
        if i == warmup {
            report.rss_mb_start = rss_mb();
            report.device_mb_start = mb(ctx.device_memory().0);
        }
        // Motions are paths over u32 iterations; a longer soak goes round again.
        let camera_now = motion.camera_at(camera, (i % (u32::MAX as u64)) as u32, seconds);
        match renderer.iterate(&camera_now) {
            Ok(times) => {
                let ms = times.total_ms();
                seconds += ms / 1e3;
            }
            Err(Error::BrokenTree { iteration, problem }) => {
                report.checks_failed += 1;
                report.failure = Some(format!("iteration {iteration}: {problem}"));
                report.iterations = i + 1;
                break;
            }
            Err(other) => return Err(other),
        }
        report.iterations = i + 1;
        if (i + 1) % sample_every == 0 {
            report.rss_mb_max = report.rss_mb_max.max(rss_mb());
        }
        progress.tick();
    }
    if report.iterations <= warmup {
        report.rss_mb_start = rss_mb();
        report.device_mb_start = mb(ctx.device_memory().0);
    }
    report.checks = renderer.checks_run();
    report.rss_mb_end = rss_mb();
    report.rss_mb_max = report.rss_mb_max.max(report.rss_mb_end);
    report.device_mb_end = mb(ctx.device_memory().0);
    report.gpu_seconds = seconds;
    report.wall_seconds = started.elapsed().as_secs_f64();
    report.health = renderer.health()?;
    report.validation_messages = ctx.validation_messages().len();
    Ok(report)
}
