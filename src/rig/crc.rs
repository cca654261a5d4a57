//! CRC-32/ISO-HDLC (the CRC of Ethernet, zlib and PNG), table driven, implemented here.
//!
//! Parameters (Rocksoft model): width 32, polynomial 0x04C11DB7 (reflected 0xEDB88320),
//! init 0xFFFFFFFF, input and output reflected, xorout 0xFFFFFFFF. Check value: the CRC of the
//! ASCII bytes `123456789` is 0xCBF43926.

/// Reflected polynomial of CRC-32/ISO-HDLC.
pub const POLY_REFLECTED: u32 = 0xEDB8_8320;

const fn make_tables() -> [[u32; 256]; 4] {
    let mut t = [[0u32; 256]; 4];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ POLY_REFLECTED
            } else {
                c >> 1
            };
            k += 1;
        }
        t[0][i] = c;
        i += 1;
    }
    // Slicing-by-4 tables: t[j][i] is the CRC of byte i followed by j zero bytes.
    let mut i = 0;
    while i < 256 {
        let mut j = 1;
        while j < 4 {
            let prev = t[j - 1][i];
            t[j][i] = (prev >> 8) ^ t[0][(prev & 0xFF) as usize];
            j += 1;
        }
        i += 1;
    }
    t
}

static TABLES: [[u32; 256]; 4] = make_tables();

/// The 256-entry byte table (entry `i` is the CRC register after shifting byte `i` through).
pub fn table() -> &'static [u32; 256] {
    &TABLES[0]
}

/// Running CRC state: `Crc32::new()`, `update` any number of times, then `finish`.
#[derive(Debug, Clone, Copy)]
pub struct Crc32 {
    reg: u32,
}

impl Default for Crc32 {
    fn default() -> Self {
        Self::new()
    }
}

impl Crc32 {
    pub const fn new() -> Self {
        Crc32 { reg: 0xFFFF_FFFF }
    }

    #[inline]
    pub fn update(&mut self, data: &[u8]) {
        let t = &TABLES;
        let mut c = self.reg;
        let mut chunks = data.chunks_exact(4);
        for w in &mut chunks {
            let v = c ^ u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
            c = t[3][(v & 0xFF) as usize]
                ^ t[2][((v >> 8) & 0xFF) as usize]
                ^ t[1][((v >> 16) & 0xFF) as usize]
                ^ t[0][(v >> 24) as usize];
        }
        for &b in chunks.remainder() {
            c = (c >> 8) ^ t[0][((c ^ b as u32) & 0xFF) as usize];
        }
        self.reg = c;
    }

    #[inline]
    pub fn finish(self) -> u32 {
        self.reg ^ 0xFFFF_FFFF
    }
}

/// CRC-32/ISO-HDLC of a byte slice.
#[inline]
pub fn crc32(data: &[u8]) -> u32 {
    let mut c = Crc32::new();
    c.update(data);
    c.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bit-at-a-time reference, straight from the definition.
    fn crc32_bitwise(data: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in data {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    (c >> 1) ^ POLY_REFLECTED
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    #[test]
    fn check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(table()[1], 0x7707_3096);
        assert_eq!(table()[255], 0x2D02_EF8D);
    }

    #[test]
    fn matches_bitwise_and_is_incremental() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 7919 % 251) as u8).collect();
        for n in [0, 1, 3, 4, 5, 17, 255, 1000] {
            assert_eq!(crc32(&data[..n]), crc32_bitwise(&data[..n]), "n = {n}");
        }
        let mut c = Crc32::new();
        c.update(&data[..13]);
        c.update(&data[13..]);
        assert_eq!(c.finish(), crc32(&data));
    }
}
