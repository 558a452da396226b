//! LZF (liblzf's format, as PCL's `binary_compressed` uses it), written here because the format is
//! 60 lines and the only crates for it wrap C.

/// Decompresses `input`, which must expand to exactly `expected` bytes.
/// Errors give the offset in `input` and what is wrong.
pub(crate) fn decompress(input: &[u8], expected: usize) -> Result<Vec<u8>, (usize, String)> {
    let mut out = Vec::with_capacity(expected);
    let mut ip = 0usize;
    while ip < input.len() {
        let ctrl = input[ip] as usize;
        let at = ip;
        ip += 1;
        if ctrl < 32 {
            let n = ctrl + 1;
            if ip + n > input.len() {
                return Err((at, format!("literal run of {n} bytes runs past the end")));
            }
            if out.len() + n > expected {
                return Err((at, "data expands past its declared size".into()));
            }
            out.extend_from_slice(&input[ip..ip + n]);
            ip += n;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                let Some(&b) = input.get(ip) else {
                    return Err((at, "back-reference length byte missing".into()));
                };
                len += b as usize;
                ip += 1;
            }
            len += 2;
            let Some(&lo) = input.get(ip) else {
                return Err((at, "back-reference offset byte missing".into()));
            };
            ip += 1;
            let back = ((ctrl & 0x1f) << 8) + lo as usize + 1;
            if back > out.len() {
                return Err((
                    at,
                    format!(
                        "back-reference {back} bytes before the start of the output (at {})",
                        out.len()
                    ),
                ));
            }
            if out.len() + len > expected {
                return Err((at, "data expands past its declared size".into()));
            }
            let start = out.len() - back;
            if back >= len {
                out.extend_from_within(start..start + len);
            } else {
                for k in 0..len {
                    let b = out[start + k];
                    out.push(b);
                }
            }
        }
    }
    if out.len() != expected {
        return Err((
            input.len(),
            format!(
                "data expands to {} bytes, header says {expected}",
                out.len()
            ),
        ));
    }
    Ok(out)
}

/// Compresses `input` in liblzf's format (greedy matching over a 3-byte hash).
pub(crate) fn compress(input: &[u8]) -> Vec<u8> {
    const HLOG: usize = 14;
    const MAX_OFF: usize = 1 << 13;
    const MAX_REF: usize = (1 << 8) + (1 << 3);
    let n = input.len();
    let mut out = Vec::with_capacity(n / 2 + 16);
    let mut table = vec![usize::MAX; 1 << HLOG];
    let mut lit_start = 0usize;
    let mut i = 0usize;
    let flush = |out: &mut Vec<u8>, from: usize, to: usize| {
        let mut s = from;
        while s < to {
            let len = (to - s).min(32);
            out.push((len - 1) as u8);
            out.extend_from_slice(&input[s..s + len]);
            s += len;
        }
    };
    while i + 2 < n {
        let h = ((input[i] as usize) << 16 | (input[i + 1] as usize) << 8 | input[i + 2] as usize)
            .wrapping_mul(2654435761)
            >> 8
            & ((1 << HLOG) - 1);
        let r = table[h];
        table[h] = i;
        if r != usize::MAX && i - r - 1 < MAX_OFF && input[r..r + 3] == input[i..i + 3] {
            let max_len = MAX_REF.min(n - i);
            let mut len = 3;
            while len < max_len && input[r + len] == input[i + len] {
                len += 1;
            }
            flush(&mut out, lit_start, i);
            let off = i - r - 1;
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
    flush(&mut out, lit_start, n);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn round_trip(data in proptest::collection::vec(0u8..4, 0..5000)) {
            let c = compress(&data);
            prop_assert_eq!(decompress(&c, data.len()).unwrap(), data);
        }

        #[test]
        fn never_panics_on_garbage(data in proptest::collection::vec(any::<u8>(), 0..200), n in 0usize..1000) {
            let _ = decompress(&data, n);
        }
    }

    #[test]
    fn compresses_repetitive_data() {
        let data = vec![7u8; 10_000];
        assert!(compress(&data).len() < 200);
    }

    #[test]
    fn bad_back_reference_is_reported() {
        // ctrl 0x20: length 1+2, offset from the next byte; nothing written yet.
        let err = decompress(&[0x20, 0x00], 3).unwrap_err();
        assert_eq!(err.0, 0);
        assert!(err.1.contains("back-reference"), "{}", err.1);
    }
}
