//! What a G-code line becomes on the serial wire: the streamer sends each line without its
//! comments and whitespace, and the byte budget counts those bytes.

/// Remove `( ... )` and `; ...` comments and all whitespace from one line.
pub fn strip_line(raw: &str) -> String {
    let mut out = String::new();
    let mut paren = false;
    for c in raw.chars() {
        if paren {
            if c == ')' {
                paren = false;
            }
            continue;
        }
        match c {
            '(' => paren = true,
            ';' => break,
            c if c.is_whitespace() => {}
            c => out.push(c),
        }
    }
    out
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
    }
}
