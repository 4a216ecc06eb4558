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

/// Reads at most `limit` bytes from `r` into a vector that grows with the data
/// actually read (doubling, capped at `limit`), so a header claiming a large
/// size over a short or compressed stream allocates no more than about twice
/// what the stream delivers.
pub(crate) fn read_at_most<R: std::io::Read>(r: &mut R, limit: u64) -> std::io::Result<Vec<u8>> {
    const CHUNK: usize = 64 << 10;
    let mut buf: Vec<u8> = Vec::new();
    let mut chunk = vec![0u8; CHUNK];
    loop {
        let left = limit - buf.len() as u64;
        let want = left.min(CHUNK as u64) as usize;
        if want == 0 {
            break;
        }
        let n = match r.read(&mut chunk[..want]) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if buf.len() + n > buf.capacity() {
            let cap = (buf.capacity() * 2)
                .max(CHUNK)
                .max(buf.len() + n)
                .min(usize::try_from(limit).unwrap_or(usize::MAX));
            buf.reserve_exact(cap - buf.len());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::read_at_most;

    #[test]
    fn read_at_most_stops_at_the_limit_and_grows_with_the_data() {
        let data = vec![7u8; 200_000];
        let v = read_at_most(&mut &data[..], 150_001).unwrap();
        assert_eq!(v.len(), 150_001);
        assert!(v.capacity() <= 150_001);
        let v = read_at_most(&mut &data[..10], u64::MAX >> 1).unwrap();
        assert_eq!(v, vec![7u8; 10]);
        assert!(v.capacity() <= 64 << 10);
        assert!(read_at_most(&mut &data[..], 0).unwrap().is_empty());
    }
}
