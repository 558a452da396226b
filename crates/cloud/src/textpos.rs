//! Positions in text files, for one-line error messages: a parser's byte offset as the
//! 1-based line and column an editor shows.

use std::ops::Range;

/// The 1-based line and column (in characters) of byte `offset` of `text`; an offset past the
/// end is the end, and one inside a character is that character.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut at = offset.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[start..].chars().count() + 1)
}

/// `line L, column C: message` for a parser error at `span` of `text` (TOML's and serde's
/// errors give one), the message on one line; just the message without a span.
pub fn at_span(text: &str, span: Option<Range<usize>>, message: &str) -> String {
    let message = message.trim().replace('\n', " ");
    match span {
        Some(s) => {
            let (l, c) = line_col(text, s.start);
            format!("line {l}, column {c}: {message}")
        }
        None => message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_become_editor_positions() {
        let t = "a = 1\nbé = x\n";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 4), (1, 5));
        assert_eq!(line_col(t, 6), (2, 1));
        // 'é' is two bytes: the = after it is the 4th character of line 2.
        assert_eq!(line_col(t, 10), (2, 4));
        assert_eq!(line_col(t, 8), (2, 2)); // inside 'é': that character
        assert_eq!(line_col(t, 999), (3, 1));
        assert_eq!(
            at_span(t, Some(6..7), "bad\nvalue\n"),
            "line 2, column 1: bad value"
        );
        assert_eq!(at_span(t, None, "bad"), "bad");
    }
}
