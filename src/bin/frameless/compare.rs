//! `frameless compare`: an image scored against a reference, as the evaluation scores its images.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;



#[derive(Args)]
pub(crate) struct CompareArgs {
    /// The image to score (PNG).
    image: PathBuf,
    /// The reference it is scored against (PNG of the same size).
    reference: PathBuf,
    /// Print one JSON object on stdout instead of text.
    #[arg(long)]
    json: bool,
}

pub(crate) fn compare(args: &CompareArgs) -> anyhow::Result<()> {
    use frameless::measure::quality;
    let (width, height, image) = frameless::framed::render::read_png(&args.image)?;
    let (ref_width, ref_height, reference) = frameless::framed::render::read_png(&args.reference)?;
    if (width, height) != (ref_width, ref_height) {
        bail!("{} is {width}x{height}, {} is {ref_width}x{ref_height}: only images of one size are compared", args.image.display(), args.reference.display());
    }
    // Per pixel the RGB differences in levels of 255, as the images hold them.
    let differences: Vec<[f64; 3]> = image.iter().zip(&reference).map(|(a, b)| std::array::from_fn(|c| ((a[c] - b[c]).abs() * 255.0).round() as f64)).collect();
    let levels: Vec<f64> = differences.iter().map(|d| d.iter().cloned().fold(0.0, f64::max)).collect();
    let channel_sum: f64 = differences.iter().flatten().sum();
    let pixels = levels.len().max(1) as f64;
    let value = serde_json::json!({
        "width": width,
        "height": height,
        "psnr_db": quality::psnr(&image, &reference),
        "ssim": quality::ssim(&image, &reference, width, height),
        "flip": quality::flip(&image, &reference, width, height),
        "mean_abs_diff": channel_sum / (3.0 * pixels),
        "max_abs_diff": levels.iter().cloned().fold(0.0, f64::max),
        "pixels_over_8_levels": levels.iter().filter(|&&l| l > 8.0).count() as f64 / pixels,
    });
    if args.json {
        say!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        say!("{}x{} pixels: PSNR {:.2} dB, SSIM {:.4}, FLIP {:.4}; RGB differences in levels of 255: mean {:.2}, max {}, {:.2}% of pixels more than 8 apart",
            width, height, value["psnr_db"].as_f64().unwrap_or(0.0), value["ssim"].as_f64().unwrap_or(0.0), value["flip"].as_f64().unwrap_or(0.0),
            value["mean_abs_diff"].as_f64().unwrap_or(0.0), value["max_abs_diff"], 100.0 * value["pixels_over_8_levels"].as_f64().unwrap_or(0.0));
    }
    Ok(())
}
