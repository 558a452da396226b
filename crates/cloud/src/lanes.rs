//! Sums over neighbourhoods in independent lanes: element k goes to lane k % [`LANES`] and the
//! lanes are added at the end, in a fixed order. The compiler keeps the lanes in vector
//! registers (a plain running sum is one serial chain it may not reorder), and the result does
//! not depend on the machine: the order of every addition is fixed by the source.

/// Lanes per sum (two `f64` fill an SSE2 register, the x86-64 baseline).
pub const LANES: usize = 2;

/// `s` as whole groups of [`LANES`] and the remainder (what `as_chunks` gives, which is newer
/// than the workspace's minimum Rust).
#[inline(always)]
pub fn lanes(s: &[f64]) -> (impl Iterator<Item = &[f64; LANES]>, &[f64]) {
    let c = s.chunks_exact(LANES);
    let rest = c.remainder();
    // Every chunk has LANES elements: the fallback is never taken.
    (c.map(|c| c.try_into().unwrap_or(&[0.0; LANES])), rest)
}

/// The sum of a lane accumulator.
#[inline(always)]
pub fn lane_sum(a: &[f64; LANES]) -> f64 {
    a[0] + a[1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_and_remainder_cover_the_slice_in_order() {
        let v: Vec<f64> = (0..7).map(f64::from).collect();
        let (groups, rest) = lanes(&v);
        let mut seen: Vec<f64> = groups.flat_map(|g| g.iter().copied()).collect();
        seen.extend_from_slice(rest);
        assert_eq!(seen, v);
        assert_eq!(rest.len(), 7 % LANES);
        assert_eq!(lane_sum(&[1.5; LANES]), 1.5 * LANES as f64);
    }
}
