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

    /// Replaces the start of each device-local buffer of `parts` with its bytes through one
    /// staging buffer and one submission (what several `upload`s do with one each).
    pub fn upload_many(ctx: &Context, parts: &[(&Buffer, &[u8])]) -> Result<(), GpuError> {
        if let Some((buffer, bytes)) = parts.iter().find(|(b, bytes)| bytes.len() as u64 > b.size) {
            return Err(GpuError::Interface { kernel: buffer.name.clone(), problem: format!("upload of {} bytes into {}", bytes.len(), buffer.size) });
        }
        let total: usize = parts.iter().map(|(_, bytes)| bytes.len().next_multiple_of(4)).sum();
        if total == 0 {
            return Ok(());
        }
        let mut staging = Buffer::new(ctx, "upload_many.staging", total as u64, BufferUsage::Upload)?;
        let mut offset = 0u64;
        let mut regions = Vec::with_capacity(parts.len());
        for (buffer, bytes) in parts {
            staging.write(offset, bytes)?;
            regions.push((*buffer, offset, bytes.len() as u64));
            offset += bytes.len().next_multiple_of(4) as u64;
        }
        let mut recorder = Recorder::new(ctx, "upload many")?;
        for (buffer, from, bytes) in regions.iter().filter(|r| r.2 > 0) {
            recorder.copy_buffer_regions(&staging, buffer, &[(*from, 0, *bytes)]);
        }
        recorder.submit()?;
        Ok(())
    }

    /// The first bytes of each device-local buffer of `parts` (a buffer and how many bytes,
    /// at most its size) read back through one readback buffer and one submission.
    pub fn download_many(ctx: &Context, parts: &[(&Buffer, u64)]) -> Result<Vec<Vec<u8>>, GpuError> {
        let sizes: Vec<u64> = parts.iter().map(|(b, n)| (*n).min(b.size)).collect();
        let total: u64 = sizes.iter().map(|n| n.next_multiple_of(4)).sum();
        let readback = Buffer::new(ctx, "download_many.readback", total.max(4), BufferUsage::Readback)?;
        let mut recorder = Recorder::new(ctx, "download many")?;
        let mut offset = 0u64;
        let mut at = Vec::with_capacity(parts.len());
        for ((buffer, _), &n) in parts.iter().zip(&sizes) {
            if n > 0 {
                recorder.copy_buffer_regions(buffer, &readback, &[(0, offset, n)]);
            }
            at.push((offset as usize, n as usize));
            offset += n.next_multiple_of(4);
        }
        recorder.submit()?;
        let bytes = readback.read()?;
        Ok(at.into_iter().map(|(from, n)| bytes[from..from + n].to_vec()).collect())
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
