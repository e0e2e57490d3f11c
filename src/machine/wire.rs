//! What a G-code line becomes on the serial wire: the streamer sends each line without its
//! comments and whitespace, and the byte budget counts those bytes.

/// Remove `( ... )` and `; ...` comments and all whitespace from one line.
pub fn strip_line(raw: &str) -> String {
    wire_chars(raw).collect()
}

/// Bytes of `raw` on the wire ([`strip_line`]'s length), without building the line: the budget
/// counts every line of a job at every merge round.
pub fn wire_len(raw: &str) -> usize {
    wire_chars(raw).map(char::len_utf8).sum()
}

/// The characters of `raw` that go on the wire, in order.
fn wire_chars(raw: &str) -> impl Iterator<Item = char> + '_ {
    let mut paren = false;
    raw.chars()
        .map_while(move |c| {
            if paren {
                paren = c != ')';
                return Some(None);
            }
            match c {
                '(' => {
                    paren = true;
                    Some(None)
                }
                ';' => None,
                c if c.is_whitespace() => Some(None),
                c => Some(Some(c)),
            }
        })
        .flatten()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_and_whitespace_do_not_go_on_the_wire() {
        assert_eq!(strip_line("G1 X10.5 Y2 ; to the corner"), "G1X10.5Y2");
        assert_eq!(strip_line("(setup) G21 (mm) G90"), "G21G90");
        assert_eq!(strip_line("; only a comment"), "");
        assert_eq!(strip_line("   "), "");
        assert_eq!(strip_line("G1 (a ; inside) X1 ; after"), "G1X1");
        for l in [
            "G1 X10.5 Y2 ; to the corner",
            "(setup) G21 (mm) G90",
            "",
            "M3 S1000",
        ] {
            assert_eq!(wire_len(l), strip_line(l).len(), "{l}");
        }
    }
}
