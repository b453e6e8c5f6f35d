//! The `frameless` command line: parse and dispatch; each command is a module of its own.

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

/// `println!` that returns the write's error from the function (which returns
/// `anyhow::Result`) instead of panicking: a closed pipe, a full disk.
macro_rules! say {
    ($($arg:tt)*) => {
        { use std::io::Write as _; writeln!(std::io::stdout().lock(), $($arg)*)? }
    };
}

mod bench;
mod common;
mod compare;
mod counters;
mod export;
mod info;
mod render;
mod run;
mod soak;
mod strategy;
mod view;

use common::with_defaults;

#[derive(Parser)]
#[command(name = "frameless", version, about = "Adaptive frameless ray casting of volume data on Vulkan compute.",
    long_about = "Adaptive frameless ray casting of volume data (CT, MRI, simulations) on a hand-written Vulkan compute engine.\n\
Runs on any Vulkan 1.3 device, including Mesa's lavapipe on the CPU. FRAMELESS_VALIDATION=1 enables the Khronos validation layer; FRAMELESS_DEVICE=<index or name> picks the device.")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the Vulkan device, driver, subgroup and timestamp properties and relevant limits.
    Info {
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Render one framed image of a volume to a PNG and print the GPU time of each stage.
    Render(render::RenderArgs),
    /// Run the adaptive frameless renderer for a number of iterations: PNG frames, a CSV of
    /// per-iteration stage times and a JSON summary (mean, sigma, min, max per stage).
    Run(run::RunArgs),
    /// Run the frameless loop for a long time and report what it leaves behind: by default
    /// 10^6 iterations of a 64x64 image under a rotating camera, the 2-d tree verified on the
    /// device every 1000 iterations, the iteration counter wrapping half way; host and device
    /// memory after the warm-up and at the end, NaNs, validation messages. The settings of
    /// run apply.
    Soak(soak::SoakArgs),
    /// Open a window and explore the volume interactively, rendered frameless (H in the
    /// window lists the keys). Needs X11 or Wayland.
    View(view::ViewArgs),
    /// Run the evaluation (thesis chapter 5): phase, distribution, SIMD-utilisation, effect and
    /// filter timings and image quality over time; writes report.md, SVG plots, CSV, JSON and
    /// a Chrome trace (open trace.json in Perfetto or chrome://tracing).
    Bench(bench::BenchArgs),
    /// Compare an image with a reference image (8-bit PNGs of one size): PSNR over RGB, SSIM,
    /// LDR-FLIP and the absolute differences in levels of 255, as the evaluation scores its
    /// images. Needs no GPU.
    Compare(compare::CompareArgs),
    /// Count the sampler's work on the counter gate's fixed, seeded scenes (steps, and warp
    /// iterations of modelled 32-lane warps) and hold it against the checked-in baseline:
    /// prints what moved and fails past the tolerance (exact on the baseline's device);
    /// --record writes the baseline again.
    Counters(counters::CountersArgs),
    /// Write a volume (a procedural one such as the thesis-size `chameleon`, or any file the
    /// loaders read) as a NIfTI-1 file, which `--volume` then maps and streams where it is
    /// uncompressed. Needs no GPU.
    Export(export::ExportArgs),
    /// Print every scene key with its default, under its documentation, as a scene file (what
    /// examples/scenes/reference.toml holds). Needs no GPU.
    Keys,
}

/// `frameless keys`: the declared defaults as a scene file.
fn keys() -> anyhow::Result<()> {
    use std::io::Write as _;
    std::io::stdout().lock().write_all(frameless::data::settings::SceneSettings::default().reference_toml().as_bytes())?;
    Ok(())
}

/// Help and version as clap writes them; a usage error as one line (the problem and the
/// values it would take), like every other error of this program.
fn exit_with(error: clap::Error) -> ! {
    use clap::error::ErrorKind;
    if matches!(error.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand) {
        error.exit();
    }
    let text = error.render().to_string();
    let line: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with("For more information")).collect();
    eprintln!("{} (--help lists the options)", line.join(" "));
    std::process::exit(2);
}

fn main() -> ExitCode {
    let matches = with_defaults(Cli::command()).try_get_matches().unwrap_or_else(|error| exit_with(error));
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|error| exit_with(error));
    let result = match &cli.command {
        Command::Info { json } => info::info(*json),
        Command::Render(args) => render::render(args),
        Command::Run(args) => run::run(args),
        Command::Soak(args) => soak::soak(args),
        Command::View(args) => view::view(args),
        Command::Bench(args) => bench::bench(args),
        Command::Compare(args) => compare::compare(args),
        Command::Counters(args) => counters::counters(args),
        Command::Export(args) => export::export(args),
        Command::Keys => keys(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of our output went away (`frameless info | head`): not an error of ours.
        Err(error) if error.chain().any(|e| e.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)) => ExitCode::SUCCESS,
        Err(error) => {
            let chain: Vec<String> = error.chain().map(|e| e.to_string()).collect();
            eprintln!("error: {}", chain.join(": "));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    /// clap's own consistency checks over every subcommand: no two flags of one command share
    /// a name (a command-specific flag and a scene setting of the same name once did).
    #[test]
    fn the_command_line_is_consistent() {
        super::with_defaults(<super::Cli as clap::CommandFactory>::command()).debug_assert();
    }
}
