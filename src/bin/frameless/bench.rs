//! `frameless bench`: the evaluation suite.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use frameless::app::bench::{Experiment, ProgressStyle, View};
use frameless::data::settings::Suite;

use crate::common::*;

#[derive(Args)]
pub(crate) struct BenchArgs {
    /// quick (small images, minutes on 2 CPU cores) or thesis (1024x768, 589,824 samples,
    /// 1000 iterations per configuration).
    #[arg(long, value_enum, default_value_t = Suite::Quick)]
    suite: Suite,
    /// Volumes, comma-separated [default: bucky,jet@64,chameleon@64 (quick) or
    /// bucky,jet@256,chameleon@256 (thesis)].
    #[arg(long, value_delimiter = ',')]
    volumes: Vec<String>,
    /// Image size WxH instead of the suite's.
    #[arg(long)]
    size: Option<String>,
    /// Measured iterations per configuration instead of the suite's.
    #[arg(long)]
    iterations: Option<u32>,
    /// Only these experiments, comma-separated [default: all].
    #[arg(long, value_enum, value_delimiter = ',')]
    only: Vec<Experiment>,
    /// Output folder.
    #[arg(long, default_value = "frameless-bench")]
    out: PathBuf,
    /// Take up a run into the same --out that was cut short (Ctrl-C, killed): the experiments
    /// it finished, with the same options, are not run again.
    #[arg(long)]
    resume: bool,
    /// The calibration table (JSON) equal_time's auto strategy chooses its method by, as an
    /// equal_time run writes it (calibration.json); several, comma-separated, are joined (runs
    /// of different scenes on one device) [default: the built-in table].
    #[arg(long, value_name = "FILE", value_delimiter = ',')]
    calibration: Vec<PathBuf>,
    /// The views equal_time sees each data set from, comma-separated: close-up (the volume
    /// filling the view) and default-view (the thesis' view, the volume about half the image's
    /// height) [default: both].
    #[arg(long, value_enum, value_delimiter = ',')]
    views: Vec<View>,
    /// The peer file equal_error matches (JSON, as `scripts/peer-vtk --equal-error` writes it:
    /// each case a scene file and the peers' ms and PSNR at their default step) [default: our
    /// own default configuration is the peer, on each --volumes data set].
    #[arg(long, value_name = "FILE")]
    peer: Option<PathBuf>,
    /// The link sort_last predicts binary swap over (sort_first its messages, scaling its
    /// gathers and compositing): one-way latency in µs and bandwidth in
    /// GB/s, as `mpirun -np 2 frameless render --distributed sort-last --measure-link` reports
    /// them (`link` in its JSON) [default: an assumed 25 GB/s without latency, stated].
    #[arg(long, value_name = "US,GBPS")]
    link: Option<String>,
    /// The cores sort_last's and sort_first's devices share on one host (lavapipe devices of
    /// one thread each, LP_NUM_THREADS=1): their parts' or shares' time shared out [default:
    /// each device its own].
    #[arg(long, value_name = "C", value_parser = clap::value_parser!(u32).range(1..))]
    host_cores: Option<u32>,
}

pub(crate) fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    use frameless::app::bench::EvaluationOptions;
    let suite = args.suite;
    let size = match &args.size {
        Some(text) => {
            let parsed = text.split_once('x').and_then(|(w, h)| Some((w.trim().parse::<u32>().ok()?, h.trim().parse::<u32>().ok()?)));
            match parsed {
                Some((w, h)) if w > 0 && h > 0 => Some((w, h)),
                _ => bail!("--size '{text}': expected WxH, for example 512x384"),
            }
        }
        None => None,
    };
    if args.iterations == Some(0) {
        bail!("--iterations must be at least 1");
    }
    let volumes = if args.volumes.is_empty() { suite.default_volumes() } else { args.volumes.clone() };
    let link = match &args.link {
        Some(text) => {
            let parsed = text.split_once(',').and_then(|(l, b)| Some((l.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?)));
            match parsed {
                Some((latency_us, gb_per_s)) if latency_us >= 0.0 && latency_us.is_finite() && gb_per_s > 0.0 && gb_per_s.is_finite() => {
                    Some(frameless::distributed::composite::Link { latency_us, gb_per_s, bytes: 0 })
                }
                _ => bail!("--link '{text}': expected LATENCY_US,GB_PER_S (a latency of at least 0, a positive bandwidth), for example 0.6,7.1"),
            }
        }
        None => None,
    };
    let ctx = open_context()?;
    // A bar on a terminal; a line a percent when stderr goes to a log.
    let options = EvaluationOptions { suite, volumes, out: args.out.clone(), size, iterations: args.iterations, only: args.only.clone(), progress: ProgressStyle::for_stderr(), resume: args.resume, calibration: args.calibration.clone(), views: args.views.clone(), peers: args.peer.clone(), link, host_cores: args.host_cores };
    let written = frameless::app::bench::run(&ctx, &options)?;
    say!("wrote {} and {} other files to {}", written.report.display(), written.files.len() - 1, args.out.display());
    let messages = ctx.validation_messages();
    if !messages.is_empty() {
        bail!("the validation layer reported {} message(s)", messages.len());
    }
    Ok(())
}
