//! The voxels of an 8- or 16-bit volume: in memory, or a raw file mapped into the address
//! space and read lazily, page by page, as they are touched (`raw::load`), so that a volume
//! streamed in bricks (`stream`) may be larger than the host's memory; a mapped file that
//! shrinks while open ends the process with a line naming it, not SIGBUS (`map_guard`).

use std::ops::Deref;
use std::sync::Arc;

/// Voxels of type `T`, read as a slice either way.
#[derive(Clone)]
pub struct Voxels<T> {
    storage: Storage<T>,
}

#[derive(Clone)]
enum Storage<T> {
    Owned(Vec<T>),
    /// The whole map holds the voxels, little-endian, from its first byte; guarded against
    /// the file shrinking (`map_guard`).
    Mapped(Arc<Guarded>),
}

/// A map and its guard, dropped guard first.
struct Guarded {
    _guard: super::map_guard::Guard,
    map: memmap2::Mmap,
}

impl<T: bytemuck::Pod> Voxels<T> {
    /// The voxels of a map of `path` holding exactly `count` voxels (None where the length or
    /// the alignment does not fit `T`).
    pub(crate) fn mapped(map: memmap2::Mmap, count: usize, path: &std::path::Path) -> Option<Voxels<T>> {
        let fits = map.len() == count * std::mem::size_of::<T>() && bytemuck::try_cast_slice::<u8, T>(&map[..]).is_ok();
        fits.then(|| Voxels { storage: Storage::Mapped(Arc::new(Guarded { _guard: super::map_guard::guard(&map, path), map })) })
    }

    /// Whether the voxels are read from a mapped file.
    pub fn is_mapped(&self) -> bool {
        matches!(self.storage, Storage::Mapped(_))
    }
}

impl<T: bytemuck::Pod> Deref for Voxels<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        match &self.storage {
            Storage::Owned(v) => v,
            // Checked when mapped.
            Storage::Mapped(guarded) => bytemuck::cast_slice(&guarded.map[..]),
        }
    }
}

impl<T> From<Vec<T>> for Voxels<T> {
    fn from(v: Vec<T>) -> Voxels<T> {
        Voxels { storage: Storage::Owned(v) }
    }
}

impl<T> FromIterator<T> for Voxels<T> {
    fn from_iter<I: IntoIterator<Item = T>>(iter: I) -> Voxels<T> {
        Voxels::from(iter.into_iter().collect::<Vec<T>>())
    }
}

impl<T: bytemuck::Pod + PartialEq> PartialEq for Voxels<T> {
    fn eq(&self, other: &Voxels<T>) -> bool {
        self[..] == other[..]
    }
}

impl<T: bytemuck::Pod> std::fmt::Debug for Voxels<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} voxels{}", self.len(), if self.is_mapped() { " (mapped)" } else { "" })
    }
}
