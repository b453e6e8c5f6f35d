//! Uses the engine for a kernel of one's own: a pipeline checked against its SPIR-V (bindings,
//! push constants by name, specialization constants by name), a buffer filled from the host,
//! a dispatch by item count under a named timestamp scope, the result read back.
//!
//!     cargo run --release --example own_kernel            # compiles the kernel below with glslc
//!     cargo run --release --example own_kernel -- my.spv  # or takes SPIR-V made elsewhere
//!
//! The kernel scales every value of a buffer by a push constant and adds a specialization
//! constant; the example checks each value against the same arithmetic on the host.

use frameless::gpu::{Binding, BindingKind, Buffer, Context, ContextOptions, Kernel, KernelDesc, PushConstants, Recorder, SpecConstant};

const SOURCE: &str = r#"#version 460
layout(local_size_x = 64) in;
layout(constant_id = 0) const uint OFFSET = 0u;
layout(std430, set = 0, binding = 0) buffer Values { float values[]; };
layout(push_constant) uniform Push { float scale; uint count; } push;
void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i < push.count) values[i] = values[i] * push.scale + float(OFFSET);
}
"#;

frameless::push_constants! {
    /// `Push` of the kernel above.
    pub struct ScalePush {
        pub scale: f32,
        pub count: u32,
    }
}

/// The kernel's SPIR-V: the file given, or `SOURCE` compiled by shaderc's glslc (`$GLSLC`).
fn spirv() -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    if let Some(path) = std::env::args().nth(1) {
        return Ok(std::fs::read(path)?);
    }
    let dir = std::env::temp_dir().join(format!("frameless-own-kernel-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let (source, binary) = (dir.join("scale.comp"), dir.join("scale.spv"));
    std::fs::write(&source, SOURCE)?;
    let glslc = std::env::var("GLSLC").unwrap_or_else(|_| "glslc".into());
    let status = std::process::Command::new(&glslc).args(["--target-env=vulkan1.2", "-g", "-o"]).arg(&binary).arg(&source).status().map_err(|e| format!("{glslc}: {e} (install glslc, or pass a .spv)"))?;
    if !status.success() {
        return Err(format!("{glslc} could not compile the kernel").into());
    }
    let words = std::fs::read(&binary)?;
    std::fs::remove_dir_all(&dir)?;
    Ok(words)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let ctx = Context::new(&ContextOptions::from_env())?;
    let spirv = spirv()?;
    let offset = 3;
    let kernel = Kernel::new(
        &ctx,
        &KernelDesc { name: "scale", spirv: &spirv, bindings: &[BindingKind::StorageBuffer], push: ScalePush::FIELDS, spec_constants: &[SpecConstant::new("OFFSET", offset)] },
    )?;
    let input: Vec<f32> = (0..1000).map(|i| i as f32 * 0.5).collect();
    let values = Buffer::with_data(&ctx, "scale.values", bytemuck::cast_slice(&input))?;
    let mut recorder = Recorder::new(&ctx, "scale")?;
    recorder.scope("scale", |r| r.dispatch(&kernel, &[Binding::Buffer(&values)], &ScalePush { scale: 2.0, count: input.len() as u32 }, [input.len() as u32, 1, 1]));
    recorder.barrier_compute_to_transfer();
    let times = recorder.submit()?;
    let output: Vec<f32> = bytemuck::pod_collect_to_vec(&values.download(&ctx)?);
    let wrong = input.iter().zip(&output).filter(|(x, y)| **x * 2.0 + offset as f32 != **y).count();
    println!("{} values scaled on {} in {:.3} ms of GPU time; {wrong} differ from the host's", input.len(), ctx.info().name, times.ms("scale"));
    if wrong > 0 || !ctx.validation_messages().is_empty() {
        return Err("the kernel's results or the validation layer disagree".into());
    }
    Ok(())
}
