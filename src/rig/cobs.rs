//! Consistent Overhead Byte Stuffing (Cheshire and Baker, 1999): removes every zero byte from a
//! frame so that a single zero can delimit frames on the wire.
//!
//! The encoded form is a sequence of blocks; each starts with a code byte `c` (1..=255) followed
//! by `c - 1` data bytes. A code below 255 means "a zero follows the block" except after the last
//! block; code 255 means 254 data bytes and no zero. Overhead is at most one byte per 254 bytes
//! plus one.

/// Largest encoded length of `n` raw bytes (without the delimiter).
pub const fn max_encoded_len(n: usize) -> usize {
    n + n / 254 + 1
}

/// Appends the COBS encoding of `src` to `out` (no delimiter).
pub fn encode(src: &[u8], out: &mut Vec<u8>) {
    out.reserve(max_encoded_len(src.len()));
    let mut code_pos = out.len();
    out.push(0);
    let mut code: u8 = 1;
    for &b in src {
        if b == 0 {
            out[code_pos] = code;
            code_pos = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                out[code_pos] = code;
                code_pos = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_pos] = code;
}

/// Why a COBS block could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CobsError {
    /// A zero byte inside the encoded data (zero is the delimiter and never encoded).
    ZeroByte { at: usize },
    /// A code byte announces more data than the block holds.
    Overrun { at: usize },
    /// The decoded data does not fit the output buffer.
    TooLong,
}

/// Decodes `src` (one encoded frame, without its delimiter) into `out`; returns the decoded
/// length. Never writes past `out.len()`.
pub fn decode(src: &[u8], out: &mut [u8]) -> Result<usize, CobsError> {
    let mut i = 0;
    let mut n = 0;
    while i < src.len() {
        let code = src[i] as usize;
        if code == 0 {
            return Err(CobsError::ZeroByte { at: i });
        }
        let start = i + 1;
        let end = i + code;
        if end > src.len() {
            return Err(CobsError::Overrun { at: i });
        }
        let block = &src[start..end];
        if block.contains(&0) {
            return Err(CobsError::ZeroByte { at: start });
        }
        if n + block.len() > out.len() {
            return Err(CobsError::TooLong);
        }
        out[n..n + block.len()].copy_from_slice(block);
        n += block.len();
        i = end;
        if code != 0xFF && i < src.len() {
            if n >= out.len() {
                return Err(CobsError::TooLong);
            }
            out[n] = 0;
            n += 1;
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enc(src: &[u8]) -> Vec<u8> {
        let mut v = Vec::new();
        encode(src, &mut v);
        v
    }

    #[test]
    fn known_vectors() {
        // The examples of the COBS paper / common references.
        assert_eq!(enc(&[]), [0x01]);
        assert_eq!(enc(&[0x00]), [0x01, 0x01]);
        assert_eq!(enc(&[0x00, 0x00]), [0x01, 0x01, 0x01]);
        assert_eq!(
            enc(&[0x11, 0x22, 0x00, 0x33]),
            [0x03, 0x11, 0x22, 0x02, 0x33]
        );
        assert_eq!(
            enc(&[0x11, 0x00, 0x00, 0x00]),
            [0x02, 0x11, 0x01, 0x01, 0x01]
        );
        let run: Vec<u8> = (1..=254).collect();
        let e = enc(&run);
        assert_eq!(e.len(), 256);
        assert_eq!(e[0], 0xFF);
        assert_eq!(e[255], 0x01);
    }

    #[test]
    fn round_trips_and_never_encodes_zero() {
        for len in [0usize, 1, 2, 253, 254, 255, 508, 509, 1000] {
            let src: Vec<u8> = (0..len).map(|i| (i % 7) as u8).collect();
            let e = enc(&src);
            assert!(!e.contains(&0));
            assert!(e.len() <= max_encoded_len(len));
            let mut out = vec![0u8; len];
            assert_eq!(decode(&e, &mut out), Ok(len));
            assert_eq!(out, src);
        }
    }

    #[test]
    fn rejects_bad_input() {
        let mut out = [0u8; 16];
        assert_eq!(
            decode(&[0x05, 1, 2], &mut out),
            Err(CobsError::Overrun { at: 0 })
        );
        assert_eq!(
            decode(&[0x03, 1, 0], &mut out),
            Err(CobsError::ZeroByte { at: 1 })
        );
        let mut small = [0u8; 2];
        assert_eq!(
            decode(&[0x04, 1, 2, 3], &mut small),
            Err(CobsError::TooLong)
        );
    }
}
