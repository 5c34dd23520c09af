//! LZF (liblzf's format), the compression of PCD `binary_compressed`.
//!
//! A stream is a sequence of tokens. A control byte `c < 32` starts a literal run of `c + 1`
//! bytes. Otherwise `len = c >> 5` (7 means "add the next byte"), then one more byte gives
//! the distance: copy `len + 2` bytes from `((c & 31) << 8 | next) + 1` bytes back (the copy
//! may overlap itself). A back reference therefore expands 3 bytes to at most 264: no valid
//! stream expands more than [`MAX_RATIO`] times, which bounds what a lying header can make
//! a reader allocate.

use crate::error::LzfError;

/// Largest possible expansion of an LZF stream (264 bytes from a 3-byte token).
pub const MAX_RATIO: u64 = 88;

const MAX_LITERAL: usize = 32;
const MAX_DISTANCE: usize = 8192;
const MAX_MATCH: usize = 264;
const HASH_BITS: u32 = 14;

/// Decompresses `input` into `out` (cleared first), which must come to exactly `declared`
/// bytes. `out` never grows beyond `declared`.
///
/// # Errors
/// [`LzfError`] naming the first inconsistency.
pub fn decompress(input: &[u8], declared: usize, out: &mut Vec<u8>) -> Result<(), LzfError> {
    out.clear();
    // Never trust `declared` for the allocation: a valid stream cannot expand more than this.
    out.reserve_exact(declared.min(input.len().saturating_mul(MAX_RATIO as usize)));
    let mut ip = 0usize;
    while ip < input.len() {
        let ctrl = usize::from(input[ip]);
        ip += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            let lit = input
                .get(ip..ip + len)
                .ok_or(LzfError::Truncated { at: ip })?;
            if out.len() + len > declared {
                return Err(LzfError::Overflow { declared });
            }
            out.extend_from_slice(lit);
            ip += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                len += usize::from(*input.get(ip).ok_or(LzfError::Truncated { at: ip })?);
                ip += 1;
            }
            len += 2;
            let low = usize::from(*input.get(ip).ok_or(LzfError::Truncated { at: ip })?);
            ip += 1;
            let distance = ((ctrl & 0x1f) << 8) + low + 1;
            if distance > out.len() {
                return Err(LzfError::BadBackReference {
                    distance,
                    at: out.len(),
                });
            }
            if out.len() + len > declared {
                return Err(LzfError::Overflow { declared });
            }
            let start = out.len() - distance;
            for k in 0..len {
                let b = out[start + k];
                out.push(b);
            }
        }
    }
    if out.len() != declared {
        return Err(LzfError::Short {
            declared,
            found: out.len(),
        });
    }
    Ok(())
}

/// Compresses `input` (greedy, one hash probe per position; liblzf's format).
#[must_use]
pub fn compress(input: &[u8]) -> Vec<u8> {
    let n = input.len();
    let mut out = Vec::with_capacity(n / 2 + 16);
    let mut table = vec![usize::MAX; 1 << HASH_BITS];
    let mut lit_start = 0usize;
    let mut i = 0usize;
    while i + 2 < n {
        let key =
            u32::from(input[i]) << 16 | u32::from(input[i + 1]) << 8 | u32::from(input[i + 2]);
        let h = (key.wrapping_mul(2_654_435_761) >> (32 - HASH_BITS)) as usize;
        let cand = table[h];
        table[h] = i;
        if cand != usize::MAX
            && i - cand <= MAX_DISTANCE
            && input[cand..cand + 3] == input[i..i + 3]
        {
            let max_len = MAX_MATCH.min(n - i);
            let mut len = 3;
            while len < max_len && input[cand + len] == input[i + len] {
                len += 1;
            }
            push_literals(&mut out, &input[lit_start..i]);
            let off = i - cand - 1;
            let l = len - 2;
            if l < 7 {
                out.push(((l << 5) | (off >> 8)) as u8);
            } else {
                out.push(((7 << 5) | (off >> 8)) as u8);
                out.push((l - 7) as u8);
            }
            out.push((off & 0xff) as u8);
            i += len;
            lit_start = i;
        } else {
            i += 1;
        }
    }
    push_literals(&mut out, &input[lit_start..]);
    out
}

fn push_literals(out: &mut Vec<u8>, mut lit: &[u8]) {
    while !lit.is_empty() {
        let k = lit.len().min(MAX_LITERAL);
        out.push((k - 1) as u8);
        out.extend_from_slice(&lit[..k]);
        lit = &lit[k..];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_repetitive_and_random_data() {
        let mut data = Vec::new();
        let mut x = 12345u32;
        for i in 0..20_000u32 {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            data.push(if i % 1000 < 500 {
                (i % 7) as u8
            } else {
                (x >> 24) as u8
            });
        }
        let c = compress(&data);
        assert!(c.len() < data.len());
        let mut out = Vec::new();
        decompress(&c, data.len(), &mut out).unwrap();
        assert_eq!(out, data);
    }

    #[test]
    fn long_zero_runs_reach_the_maximal_ratio_bound() {
        let data = vec![0u8; 100_000];
        let c = compress(&data);
        assert!((data.len() as u64) <= MAX_RATIO * c.len() as u64);
        let mut out = Vec::new();
        decompress(&c, data.len(), &mut out).unwrap();
        assert_eq!(out, data);
    }

    #[test]
    fn corrupt_streams_are_errors() {
        let mut out = Vec::new();
        assert_eq!(
            decompress(&[5, 1, 2], 6, &mut out),
            Err(LzfError::Truncated { at: 1 })
        );
        assert!(matches!(
            decompress(&[0x20, 0x05], 10, &mut out),
            Err(LzfError::BadBackReference { .. })
        ));
        assert_eq!(
            decompress(&[1, 1, 2], 1, &mut out),
            Err(LzfError::Overflow { declared: 1 })
        );
        assert_eq!(
            decompress(&[0, 9], 2, &mut out),
            Err(LzfError::Short {
                declared: 2,
                found: 1
            })
        );
    }
}
