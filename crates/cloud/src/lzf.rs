//! LZF (liblzf's format, as PCL's `binary_compressed` uses it), written here because the format is
//! 60 lines and the only crates for it wrap C.

/// Decompresses `input`, which must expand to exactly `expected` bytes, into one buffer (the
/// tests' reference for [`decompress_into`]). Errors give the offset in `input` and what is wrong.
#[cfg(test)]
pub(crate) fn decompress(input: &[u8], expected: usize) -> Result<Vec<u8>, (usize, String)> {
    let mut out = Vec::with_capacity(expected);
    decompress_into(input, expected, WINDOW, |_, bytes| {
        out.extend_from_slice(bytes)
    })?;
    Ok(out)
}

/// The window [`decompress_into`] decodes in: 256 kB, a second-level cache's worth.
pub(crate) const WINDOW: usize = 256 << 10;

/// How far back an LZF back reference reaches.
const HISTORY: usize = 1 << 13;

/// Decompresses `input`, which must expand to exactly `expected` bytes, handing the output to
/// `sink(start, bytes)` in order, a stretch at a time (`start`: the stretch's offset in the
/// whole output; each stretch begins where the last ended). Errors give the offset in `input`
/// and what is wrong; the sink may have had part of the output by then.
///
/// The output is decoded in a buffer of `window` bytes (at least 16 kB) plus a 32-byte tail,
/// never the whole output at once: when the next token might not fit, what the buffer holds is
/// handed over and its last 8 kB (as far back as a back reference reaches) moved to its start.
/// So a 6 MB Kinect frame is decoded in cache, and its columns read from there, instead of
/// through a 6 MB buffer that costs 1,500 page faults to fill (see README, "Start to exit").
///
/// Within the buffer, written by offset: literal runs and back references at least 16 bytes
/// back copy whole 32- and 16-byte blocks (fixed-size copies the compiler turns into a few
/// vector moves; what they write past the run's end is overwritten by the next one or cut off
/// with the tail), other back references are one `copy_within`, and an overlapping one (period
/// shorter than its length, as in the NaN runs of an organized cloud) copies its period and then
/// doubles it. Written here because it decodes a Kinect frame in about a third of the time of
/// pushing byte by byte.
pub(crate) fn decompress_into(
    input: &[u8],
    expected: usize,
    window: usize,
    mut sink: impl FnMut(usize, &[u8]),
) -> Result<(), (usize, String)> {
    const TAIL: usize = 32;
    // The longest token: a back reference of 7 + 255 + 2 bytes, rounded up to whole 16-byte
    // blocks.
    const TOKEN: usize = 272;
    let window = window.max(2 * HISTORY).min(expected.max(1));
    let mut out = vec![0u8; window + TOKEN + TAIL];
    // out[0] is byte `base` of the whole output; out[..flushed] has been handed to the sink.
    let mut base = 0usize;
    let mut flushed = 0usize;
    let mut op = 0usize;
    let mut ip = 0usize;
    while ip < input.len() {
        if op >= window {
            sink(base + flushed, &out[flushed..op]);
            let keep = HISTORY.min(op);
            out.copy_within(op - keep..op, 0);
            base += op - keep;
            op = keep;
            flushed = keep;
        }
        let ctrl = input[ip] as usize;
        let at = ip;
        ip += 1;
        if ctrl < 32 {
            let n = ctrl + 1;
            if ip + n > input.len() {
                return Err((at, format!("literal run of {n} bytes runs past the end")));
            }
            if base + op + n > expected {
                return Err((at, "data expands past its declared size".into()));
            }
            // op < window, so the 32 bytes from op fit before the tail's end.
            if ip + 32 <= input.len() {
                out[op..op + 32].copy_from_slice(&input[ip..ip + 32]);
            } else {
                out[op..op + n].copy_from_slice(&input[ip..ip + n]);
            }
            op += n;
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
            if back > base + op {
                return Err((
                    at,
                    format!(
                        "back-reference {back} bytes before the start of the output (at {})",
                        base + op
                    ),
                ));
            }
            if base + op + len > expected {
                return Err((at, "data expands past its declared size".into()));
            }
            // back ≤ HISTORY ≤ op whenever base > 0: the reference lies in the buffer.
            let start = op - back;
            if back >= 16 {
                // Each 16-byte block's source ends at or before its destination starts, and
                // lies in output already final.
                let mut k = 0;
                while k < len {
                    let (done, rest) = out.split_at_mut(op + k);
                    rest[..16].copy_from_slice(&done[start + k..start + k + 16]);
                    k += 16;
                }
            } else if back >= len {
                out.copy_within(start..start + len, op);
            } else {
                // out[op + i] = out[start + i mod back]: copy whole periods from `start`, the
                // copied stretch doubling each time, then the rest.
                let mut done = 0;
                while done < len {
                    let chunk = (len - done).min(back + done);
                    out.copy_within(start..start + chunk, op + done);
                    done += chunk;
                }
            }
            op += len;
        }
    }
    if base + op != expected {
        return Err((
            input.len(),
            format!(
                "data expands to {} bytes, header says {expected}",
                base + op
            ),
        ));
    }
    sink(base + flushed, &out[flushed..op]);
    Ok(())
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
        fn round_trip_periodic(period in proptest::collection::vec(any::<u8>(), 1..40), reps in 1usize..200, tail in proptest::collection::vec(any::<u8>(), 0..10)) {
            // Runs whose period is shorter than the back reference: the overlapping copies.
            let mut data: Vec<u8> = period.iter().copied().cycle().take(period.len() * reps).collect();
            data.extend(tail);
            let c = compress(&data);
            prop_assert_eq!(decompress(&c, data.len()).unwrap(), data);
        }

        #[test]
        fn a_small_window_hands_over_the_same_bytes_in_order(
            period in proptest::collection::vec(0u8..3, 1..30),
            noise in proptest::collection::vec(any::<u8>(), 0..3000),
            reps in 1usize..3000,
        ) {
            // Longer than several 16 kB windows, with back references across their seams.
            let mut data: Vec<u8> = period.iter().copied().cycle().take(period.len() * reps).collect();
            data.extend(&noise);
            data.extend(period.iter().copied().cycle().take(20_000));
            data.extend(&noise);
            let c = compress(&data);
            let mut got = Vec::new();
            let mut stretches = 0;
            decompress_into(&c, data.len(), 16 << 10, |start, bytes| {
                assert_eq!(start, got.len(), "stretches follow each other");
                got.extend_from_slice(bytes);
                stretches += 1;
            })
            .unwrap();
            prop_assert_eq!(&got, &data);
            prop_assert!(stretches >= data.len() / (16 << 10));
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
