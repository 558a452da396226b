//! What the commands read back from the processes they run (`bench`'s per-input children,
//! `eval segment --against`'s segmenter).

/// The last non-empty line of a process's output, trimmed ("" when it printed none).
pub fn last_line(output: &[u8]) -> String {
    String::from_utf8_lossy(output)
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("")
        .trim()
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::last_line;

    #[test]
    fn the_last_line_skips_trailing_blank_lines() {
        assert_eq!(
            last_line(b"progress\nerror: x.pcd: bad\n\n  \n"),
            "error: x.pcd: bad"
        );
        assert_eq!(last_line(b""), "");
        assert_eq!(last_line(b"\n\n"), "");
    }
}
