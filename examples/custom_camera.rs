//! Runs the adaptive frameless loop under a camera path of one's own and reads, each
//! iteration, every kernel's GPU timestamps and the sampler's SIMD counter (the lanes'
//! ray-marching steps over what their subgroups' longest rays cost).
//!
//!     cargo run --release --example custom_camera

use frameless::data::camera::Camera;
use frameless::frameless::{FramelessRenderer, FramelessSettings};
use frameless::gpu::{Context, ContextOptions};
use frameless::scene::SceneSettings;
use frameless::data::transfer::TransferFunction;
use frameless::data::volume::procedural;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut scene = SceneSettings::default();
    scene.image.width = 256;
    scene.image.height = 256;
    scene.sampler.ratio = 0.25;
    scene.sampler.count_steps = true; // compiles the SIMD counter into the sampler
    let settings = FramelessSettings::of(&scene);
    settings.check()?;

    let ctx = Context::new(&ContextOptions::from_env())?;
    let tf = TransferFunction::from_spec("bone")?;
    let mut renderer = FramelessRenderer::new(&ctx, procedural("bucky", None)?, &tf, settings)?;
    for iteration in 0..20 {
        // The path: a slow orbit that rises, then stops.
        let t = iteration.min(12) as f64;
        let camera = Camera::orbit(30.0 + 3.0 * t, 10.0 + t, 2.2, 40.0);
        let times = renderer.iterate(&camera)?;
        let stages: Vec<String> = times.scopes.iter().map(|(name, ns)| format!("{name} {:.2}", ns / 1e6)).collect();
        let utilisation = renderer.coherence()?.map_or(f64::NAN, |c| c.utilisation());
        println!("iteration {iteration:2}: {:.2} ms [{}], SIMD utilisation {utilisation:.3}", times.total_ms(), stages.join(", "));
    }
    Ok(())
}
