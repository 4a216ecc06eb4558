//! Allocation limits for readers: a header's claim is checked against these
//! before any buffer is allocated, and decompression stops once the data exceed
//! what the header claims.

/// Limits applied while reading untrusted files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadLimits {
    /// Largest number of samples a raster may claim (default 2³⁰ ≈ 1.07 G).
    pub max_voxels: u64,
    /// Largest header, in bytes, before the reader gives up looking for its end.
    pub max_header_bytes: usize,
}

impl Default for ReadLimits {
    fn default() -> Self {
        Self {
            max_voxels: 1 << 30,
            max_header_bytes: 1 << 20,
        }
    }
}
