//! CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320, init and final xor 0xFFFFFFFF):
//! the checksum of zlib, PNG and Python's `zlib.crc32`, so any tool can verify a blob.
//!
//! Slicing-by-8: eight 1 KiB tables, built at compile time (they live in flash: 8 KiB), fold
//! eight bytes per step with eight table lookups instead of one lookup per byte — about 1.6
//! instructions per byte on x86-64 against 7 for the byte-wise loop (`benches/README.md`).
//! The byte-wise loop finishes the tail and is kept as the reference the tests check against.

const fn byte_table() -> [u32; 256] {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

/// `TABLES[k][b]`: the CRC of byte `b` followed by `k` zero bytes.
const TABLES: [[u32; 256]; 8] = {
    let mut t = [[0u32; 256]; 8];
    t[0] = byte_table();
    let mut k = 1;
    while k < 8 {
        let mut i = 0;
        while i < 256 {
            let prev = t[k - 1][i];
            t[k][i] = (prev >> 8) ^ t[0][(prev & 0xFF) as usize];
            i += 1;
        }
        k += 1;
    }
    t
};

/// The byte-wise update (the tail, and the reference).
#[inline]
fn update_bytes(mut c: u32, bytes: &[u8]) -> u32 {
    for &b in bytes {
        c = TABLES[0][((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8);
    }
    c
}

/// CRC-32 of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = Crc32::new();
    c.update(bytes);
    c.finish()
}

/// CRC-32 computed over several pieces (a file read in chunks): `update` with each in order,
/// then `finish`; equal to [`crc32`] of their concatenation.
#[derive(Clone, Copy, Debug)]
pub struct Crc32(u32);

impl Default for Crc32 {
    fn default() -> Self {
        Crc32::new()
    }
}

impl Crc32 {
    /// Nothing yet.
    pub const fn new() -> Self {
        Crc32(0xFFFF_FFFF)
    }
    /// Takes in `bytes` (slicing-by-8, the byte-wise loop for the tail).
    pub fn update(&mut self, bytes: &[u8]) {
        let mut c = self.0;
        let mut chunks = bytes.chunks_exact(8);
        for b in &mut chunks {
            let lo = c ^ u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            c = TABLES[7][(lo & 0xFF) as usize]
                ^ TABLES[6][((lo >> 8) & 0xFF) as usize]
                ^ TABLES[5][((lo >> 16) & 0xFF) as usize]
                ^ TABLES[4][(lo >> 24) as usize]
                ^ TABLES[3][usize::from(b[4])]
                ^ TABLES[2][usize::from(b[5])]
                ^ TABLES[1][usize::from(b[6])]
                ^ TABLES[0][usize::from(b[7])];
        }
        self.0 = update_bytes(c, chunks.remainder());
    }
    /// The checksum of everything taken in.
    pub fn finish(self) -> u32 {
        self.0 ^ 0xFFFF_FFFF
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn check_value() {
        // The standard check value of CRC-32/ISO-HDLC.
        assert_eq!(super::crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(super::crc32(b""), 0);
        // In pieces of any size, the same checksum.
        let data: [u8; 37] = core::array::from_fn(|i| (i * 7 + 3) as u8);
        for cut in [0, 1, 5, 8, 13, 36, 37] {
            let mut c = super::Crc32::new();
            c.update(&data[..cut]);
            c.update(&data[cut..]);
            assert_eq!(c.finish(), super::crc32(&data), "cut at {cut}");
        }
    }

    #[test]
    fn slicing_equals_the_byte_wise_reference_at_every_length_and_offset() {
        let data: [u8; 300] = core::array::from_fn(|i| (i as u32).wrapping_mul(2_654_435_761).rotate_left(7) as u8);
        for start in 0..9 {
            for end in start..data.len() {
                let bytes = &data[start..end];
                assert_eq!(super::crc32(bytes), super::update_bytes(0xFFFF_FFFF, bytes) ^ 0xFFFF_FFFF, "{start}..{end}");
            }
        }
    }
}
