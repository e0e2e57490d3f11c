//! Bounded line reading for the text formats (ASCII STL, OBJ, ASCII PLY): no line longer than
//! [`MAX_LINE`], no binary bytes, every line end counted once.

use std::io::BufRead;

use super::MAX_LINE;

/// Why a line could not be read.
#[derive(Debug)]
enum LineError {
    /// Reading failed.
    Io(std::io::Error),
    /// The line is longer than [`MAX_LINE`].
    TooLong,
    /// The line holds a byte no text mesh file has (a NUL or other control character), at this
    /// 1-based column.
    Binary { column: usize, byte: u8 },
}

/// A text file read line by line with bounded memory: lines end at `\n`, `\r\n` or a lone `\r`;
/// none may be longer than [`MAX_LINE`] or hold binary bytes. A UTF-8 byte order mark is skipped,
/// and a DOS end-of-file mark (Ctrl-Z, 0x1A) ends the text. A line that lies whole in the
/// reader's buffer is handed out from there, uncopied.
pub(super) struct Lines<R> {
    r: R,
    /// A line that spans buffer refills, copied together.
    buf: Vec<u8>,
    /// 1-based number of the line last returned.
    number: usize,
    /// The last line ended with `\r`: a `\n` right after it belongs to that line end.
    after_cr: bool,
    /// Bytes of the reader's buffer to consume before the next line (the line last returned).
    pending: usize,
    /// A DOS end-of-file mark was met: no more lines.
    ended: bool,
    /// The format, for messages ("OBJ", "ASCII STL").
    format: &'static str,
}

/// The DOS end-of-file mark (Ctrl-Z), which old Windows tools append to text files.
const DOS_EOF: u8 = 0x1A;

/// Where [`Lines::scan`] left the next line.
enum Scan {
    /// No more lines.
    End,
    /// The first `n` bytes of the reader's buffer.
    InBuffer(usize),
    /// In `buf`.
    Copied,
}

impl<R: BufRead> Lines<R> {
    pub(super) fn new(r: R, format: &'static str) -> Self {
        Lines {
            r,
            buf: Vec::new(),
            number: 0,
            after_cr: false,
            pending: 0,
            ended: false,
            format,
        }
    }

    /// The next line's 1-based number and text, without its line end; `None` at the end of the
    /// file; the error is a message starting "line N".
    pub(super) fn next_line(&mut self) -> std::result::Result<Option<(usize, &[u8])>, String> {
        self.r.consume(std::mem::take(&mut self.pending));
        let (number, format) = (self.number + 1, self.format);
        let scan = self.scan().map_err(|e| line_error(e, number, format))?;
        let line = match scan {
            Scan::End => return Ok(None),
            // The buffer is not refilled while it holds unconsumed bytes.
            Scan::InBuffer(n) => match self.r.fill_buf() {
                Ok(b) => &b[..n],
                Err(e) => return Err(line_error(LineError::Io(e), number, format)),
            },
            Scan::Copied => &self.buf[..],
        };
        let line = if number == 1 {
            line.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(line)
        } else {
            line
        };
        Ok(Some((number, line)))
    }

    /// Find the next line (counting it): in the reader's buffer, or copied into `buf`.
    fn scan(&mut self) -> std::result::Result<Scan, LineError> {
        self.buf.clear();
        if self.ended {
            return Ok(Scan::End);
        }
        let mut any = false;
        loop {
            let avail = match self.r.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(LineError::Io(e)),
            };
            if avail.is_empty() {
                return Ok(if any { Scan::Copied } else { Scan::End });
            }
            if std::mem::take(&mut self.after_cr) && avail[0] == b'\n' {
                self.r.consume(1);
                continue;
            }
            if !any {
                any = true;
                self.number += 1;
            }
            let stop = avail
                .iter()
                .position(|&b| b < 0x20 && !matches!(b, b'\t' | 0x0B | 0x0C));
            let take = stop.unwrap_or(avail.len());
            if self.buf.len() + take > MAX_LINE {
                return Err(LineError::TooLong);
            }
            match stop.map(|i| avail[i]) {
                None => {
                    self.buf.extend_from_slice(avail);
                    self.r.consume(take);
                }
                Some(end @ (b'\n' | b'\r' | DOS_EOF)) => {
                    self.after_cr = end == b'\r';
                    self.ended = end == DOS_EOF;
                    if self.buf.is_empty() {
                        self.pending = take + 1;
                        return Ok(Scan::InBuffer(take));
                    }
                    self.buf.extend_from_slice(&avail[..take]);
                    self.r.consume(take + 1);
                    return Ok(Scan::Copied);
                }
                Some(byte) => {
                    return Err(LineError::Binary {
                        column: self.buf.len() + take + 1,
                        byte,
                    });
                }
            }
        }
    }
}

/// The message for a line that could not be read, as "line N: ..." (`format` names the format).
fn line_error(e: LineError, number: usize, format: &str) -> String {
    match e {
        LineError::Io(e) => format!("line {number}: read error: {e}"),
        LineError::TooLong => format!(
            "line {number} is longer than {} KiB: not a text mesh file (an {format} line holds a \
             few numbers)",
            MAX_LINE >> 10
        ),
        LineError::Binary { column, byte } => format!(
            "line {number}, column {column}: binary byte 0x{byte:02X}: not a text {format} file"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::BufReader;

    fn lines(text: &[u8]) -> Vec<String> {
        let mut l = Lines::new(BufReader::with_capacity(3, text), "OBJ");
        let mut out = Vec::new();
        while let Some((n, s)) = l.next_line().unwrap() {
            out.push(format!("{n}:{}", String::from_utf8_lossy(s)));
        }
        out
    }

    #[test]
    fn line_ends_of_every_kind_count_once() {
        assert_eq!(lines(b"ab\ncd\r\nef\rgh"), ["1:ab", "2:cd", "3:ef", "4:gh"]);
        assert_eq!(lines(b"a\r\n\r\nb\n"), ["1:a", "2:", "3:b"]);
        assert_eq!(lines(b""), Vec::<String>::new());
        assert_eq!(lines(b"\n"), ["1:"]);
        assert_eq!(lines(b"\xEF\xBB\xBFv 1\n"), ["1:v 1"]);
        assert_eq!(lines(b"a\nb\x1A\0junk\n"), ["1:a", "2:b"]);
    }

    #[test]
    fn long_lines_and_binary_bytes_stop_the_reader() {
        let long = vec![b'x'; MAX_LINE + 1];
        let mut l = Lines::new(BufReader::new(&long[..]), "OBJ");
        let e = l.next_line().unwrap_err();
        assert!(e.starts_with("line 1 is longer than 64 KiB"), "{e}");
        let mut l = Lines::new(BufReader::new(&b"ok\nab\0c"[..]), "OBJ");
        assert!(l.next_line().is_ok());
        let e = l.next_line().unwrap_err();
        assert!(e.starts_with("line 2, column 3: binary byte 0x00"), "{e}");
    }
}
