//! Filling and reading buffers and images through staging copies: the transfers that
//! record commands, so that `memory` (the resources) needs no `recorder`.

use super::context::Context;
use super::error::GpuError;
use super::memory::{Buffer, BufferUsage, Image, TexelFormat};
use super::recorder::Recorder;

impl Buffer {
    /// A device-local storage buffer holding `bytes`, uploaded through a staging buffer.
    pub fn with_data(ctx: &Context, name: &str, bytes: &[u8]) -> Result<Buffer, GpuError> {
        let buffer = Buffer::new(ctx, name, bytes.len() as u64, BufferUsage::Storage)?;
        buffer.upload(ctx, bytes)?;
        Ok(buffer)
    }

    /// Replaces the start of a device-local buffer with `bytes` through a staging buffer.
    pub fn upload(&self, ctx: &Context, bytes: &[u8]) -> Result<(), GpuError> {
        if bytes.len() as u64 > self.size {
            return Err(GpuError::Interface { kernel: self.name.clone(), problem: format!("upload of {} bytes into {}", bytes.len(), self.size) });
        }
        if bytes.is_empty() {
            return Ok(());
        }
        let mut staging = Buffer::new(ctx, &format!("{}.staging", self.name), bytes.len() as u64, BufferUsage::Upload)?;
        staging.write(0, bytes)?;
        let mut recorder = Recorder::new(ctx, &format!("upload {}", self.name))?;
        recorder.copy_buffer(&staging, self, bytes.len() as u64);
        recorder.submit()?;
        Ok(())
    }

    /// Copies a device-local buffer back to the host.
    pub fn download(&self, ctx: &Context) -> Result<Vec<u8>, GpuError> {
        if self.usage != BufferUsage::Storage {
            return self.read().map(|s| s.to_vec());
        }
        let readback = Buffer::new(ctx, &format!("{}.readback", self.name), self.size, BufferUsage::Readback)?;
        let mut recorder = Recorder::new(ctx, &format!("download {}", self.name))?;
        recorder.copy_buffer(self, &readback, self.size);
        recorder.submit()?;
        readback.read().map(|s| s.to_vec())
    }
}

impl Image {
    /// A 3-D image filled with `texels` (tightly packed, x fastest) through staging.
    pub fn new_3d(ctx: &Context, name: &str, extent: [u32; 3], format: TexelFormat, texels: &[u8]) -> Result<Image, GpuError> {
        let limit = ctx.info().max_image_dimension_3d;
        if extent.iter().any(|&e| e > limit || e == 0) {
            return Err(GpuError::Unsupported(format!(
                "a 3-D image of {}x{}x{} (maxImageDimension3D is {limit}); resample to NAME@{limit} or smaller",
                extent[0], extent[1], extent[2]
            )));
        }
        Image::create(ctx, name, extent, true, format, texels)?.fill(ctx, texels)
    }

    /// A 2-D image filled with `texels` (tightly packed rows) through staging.
    pub fn new_2d(ctx: &Context, name: &str, extent: [u32; 2], format: TexelFormat, texels: &[u8]) -> Result<Image, GpuError> {
        let limit = ctx.info().max_image_dimension_2d;
        if extent.iter().any(|&e| e > limit || e == 0) {
            return Err(GpuError::Unsupported(format!("a 2-D image of {}x{} (maxImageDimension2D is {limit})", extent[0], extent[1])));
        }
        Image::create(ctx, name, [extent[0], extent[1], 1], false, format, texels)?.fill(ctx, texels)
    }

    /// Uploads `texels` into a freshly created image through a staging buffer.
    fn fill(self, ctx: &Context, texels: &[u8]) -> Result<Image, GpuError> {
        let (name, result) = (self.name.clone(), self);
        let mut staging = Buffer::new(ctx, &format!("{name}.staging"), texels.len() as u64, BufferUsage::Upload)?;
        staging.write(0, texels)?;
        let mut recorder = Recorder::new(ctx, &format!("upload {name}"))?;
        recorder.upload_image(&staging, &result);
        recorder.submit()?;
        Ok(result)
    }

    /// Copies the image back to the host, tightly packed.
    pub fn download(&self, ctx: &Context) -> Result<Vec<u8>, GpuError> {
        let bytes = self.extent.iter().map(|&e| e as u64).product::<u64>() * self.format.bytes();
        let readback = Buffer::new(ctx, &format!("{}.readback", self.name), bytes, BufferUsage::Readback)?;
        let mut recorder = Recorder::new(ctx, &format!("download {}", self.name))?;
        recorder.download_image(self, &readback);
        recorder.submit()?;
        readback.read().map(|s| s[..bytes as usize].to_vec())
    }
}
