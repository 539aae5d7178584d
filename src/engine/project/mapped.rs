//! A read-only memory mapping of a project cache file of `f32` samples: the one place of the
//! project store allowed `unsafe` (mapping a file is, because the file could change under
//! the mapping).

#![allow(unsafe_code)]

/// A read-only mapping of a cache file whose length was checked to be whole `f32`s.
pub struct Mapped {
    map: memmap2::Mmap,
}

impl Mapped {
    /// Maps `file` when it holds exactly `samples` `f32`s (`None` otherwise, for an empty
    /// file, or when mapping fails).
    pub fn open(file: &std::fs::File, samples: u64) -> Option<Self> {
        if samples == 0 || file.metadata().ok()?.len() != samples.checked_mul(4)? {
            return None;
        }
        // SAFETY: the mapping is read-only and private to this process. Project cache files
        // are only ever replaced by a rename (`atomic::write_atomic`), which leaves this
        // inode and its contents as they are; nothing in retake truncates or rewrites one in
        // place. Someone truncating the file by hand while it is mapped is the case left (a
        // read past the new end faults), as with any mapped file.
        let map = unsafe { memmap2::Mmap::map(file) }.ok()?;
        // A mapping is page-aligned, so this cannot fail; checked here once so that
        // `samples` never can.
        bytemuck::try_cast_slice::<u8, f32>(&map).ok()?;
        Some(Self { map })
    }

    pub fn samples(&self) -> &[f32] {
        bytemuck::cast_slice(&self.map)
    }
}
