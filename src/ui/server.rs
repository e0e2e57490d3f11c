//! The ui's HTTP/1.1 connections: request heads capped at [`MAX_HEAD_BYTES`] (431 above), bodies
//! refused from their `Content-Length` alone (413 before a byte is read), keep-alive, one thread
//! per connection, a lingering close so a refused client still reads its answer. What a request
//! means is the [`Service`]'s business.

use std::io::{self, Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use crate::ui::request::ApiError;

/// Largest request line plus headers (bytes); more is a 431.
pub(super) const MAX_HEAD_BYTES: usize = 64 << 10;

/// Most headers in one request; more is a 431.
const MAX_HEADERS: usize = 128;

/// Most connections served at once; more are answered 503 and closed.
const MAX_CONNECTIONS: usize = 256;

/// A connection silent this long (between requests or inside one) is closed.
const READ_TIMEOUT: Duration = Duration::from_secs(30);

/// After a refusal, how long and how much of what the client still sends is read and dropped
/// before closing: closing with unread bytes resets the connection and can destroy the answer.
const LINGER: Duration = Duration::from_secs(2);
const LINGER_BYTES: u64 = 64 << 20;

/// An answer: status, content type and bytes.
pub(super) struct Answer {
    /// HTTP status.
    pub(super) status: u16,
    /// The `Content-Type`.
    pub(super) content_type: &'static str,
    /// The bytes.
    pub(super) body: Vec<u8>,
}

impl Answer {
    /// A JSON answer.
    pub(super) fn json(status: u16, v: &serde_json::Value) -> Answer {
        Answer {
            status,
            content_type: "application/json",
            body: v.to_string().into_bytes(),
        }
    }
    /// `{"error": message}` with the error's status.
    pub(super) fn error(e: &ApiError) -> Answer {
        Answer::json(e.status, &serde_json::json!({ "error": e.message }))
    }
    /// Bytes of `content_type`.
    pub(super) fn bytes(content_type: &'static str, body: Vec<u8>) -> Answer {
        Answer {
            status: 200,
            content_type,
            body,
        }
    }
}

/// What the server asks of the application, request by request.
pub(super) trait Service: Send + Sync + 'static {
    /// Check a request from its head, before its body is read (`length`: the bytes the head
    /// announces): the client's id, or the refusal to answer.
    fn admit(&self, head: &Head, length: u64) -> Result<String, ApiError>;
    /// The answer to an admitted request from `client` with its `body`.
    fn answer(&self, head: &Head, client: &str, body: &[u8]) -> Answer;
}

/// A request method.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Method {
    /// GET.
    Get,
    /// HEAD (answered as GET without the body).
    Head,
    /// POST.
    Post,
    /// Anything else, as sent.
    Other(String),
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Method::Get => "GET",
            Method::Head => "HEAD",
            Method::Post => "POST",
            Method::Other(m) => m,
        })
    }
}

/// A request's line and headers, before its body is read.
#[derive(Debug, Clone)]
pub(super) struct Head {
    /// The method.
    pub method: Method,
    /// The request target as sent (path and query).
    pub target: String,
    /// Header names and values, in order.
    pub headers: Vec<(String, String)>,
}

impl Head {
    /// The value of header `name` (case-insensitive), if any.
    pub(super) fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
}

/// Accept connections on `listener` until `stop` is set; each is served in its own thread.
pub(super) fn run<S: Service>(
    listener: &TcpListener,
    service: &Arc<S>,
    stop: &AtomicBool,
) -> io::Result<()> {
    listener.set_nonblocking(true)?;
    let open = Arc::new(AtomicUsize::new(0));
    while !stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, _)) => {
                let (service, open) = (service.clone(), open.clone());
                if open.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
                    open.fetch_sub(1, Ordering::SeqCst);
                    std::thread::spawn(move || {
                        let busy = ApiError::new(
                            503,
                            format!("{MAX_CONNECTIONS} connections are open: try again"),
                        );
                        refuse(stream, &Answer::error(&busy));
                    });
                    continue;
                }
                std::thread::spawn(move || {
                    serve(stream, &*service);
                    open.fetch_sub(1, Ordering::SeqCst);
                });
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10));
            }
            // A connection reset before it was accepted: nothing to serve.
            Err(e) if e.kind() == io::ErrorKind::ConnectionAborted => {}
            Err(e) => {
                eprintln!("buoyant ui: accepting a connection: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    Ok(())
}

/// Serve the requests of one connection until it closes, asks to, or a request is refused.
fn serve<S: Service>(stream: TcpStream, service: &S) {
    let mut stream = stream;
    if stream.set_nonblocking(false).is_err()
        || stream.set_read_timeout(Some(READ_TIMEOUT)).is_err()
    {
        return;
    }
    let _ = stream.set_nodelay(true);
    // Bytes read past the end of the last request (a pipelined next one).
    let mut buf = Vec::new();
    loop {
        let end = match read_head(&mut stream, &mut buf) {
            Ok(Some(end)) => end,
            Ok(None) => return,
            Err(HeadError::Io) => return,
            Err(HeadError::TooLarge) => {
                let e = ApiError::new(
                    431,
                    format!(
                        "the request line and headers are larger than the {} KiB limit",
                        MAX_HEAD_BYTES >> 10
                    ),
                );
                return refuse(stream, &Answer::error(&e));
            }
        };
        let (head, keep_alive) = match parse_head(&buf[..end]) {
            Ok(h) => h,
            Err(e) => return refuse(stream, &Answer::error(&e)),
        };
        buf.drain(..end);
        let length = match body_length(&head) {
            Ok(n) => n,
            Err(e) => return refuse(stream, &Answer::error(&e)),
        };
        let client = match service.admit(&head, length) {
            Ok(c) => c,
            Err(e) => return refuse(stream, &Answer::error(&e)),
        };
        if length > 0
            && head
                .header("Expect")
                .is_some_and(|v| v.eq_ignore_ascii_case("100-continue"))
            && stream.write_all(b"HTTP/1.1 100 Continue\r\n\r\n").is_err()
        {
            return;
        }
        let Ok(body) = read_body(&mut stream, &mut buf, length as usize) else {
            return;
        };
        let answer = service.answer(&head, &client, &body);
        if write_answer(
            &mut stream,
            &answer,
            head.method == Method::Head,
            keep_alive,
        )
        .is_err()
            || !keep_alive
        {
            return linger(stream);
        }
    }
}

/// Why a request head could not be read.
enum HeadError {
    /// Over [`MAX_HEAD_BYTES`].
    TooLarge,
    /// The connection failed or timed out inside a head.
    Io,
}

/// Read until `buf` holds a whole request head; its length (up to and including the blank
/// line). `None` when the connection closed (or went idle) between requests.
fn read_head(stream: &mut TcpStream, buf: &mut Vec<u8>) -> Result<Option<usize>, HeadError> {
    let mut chunk = [0u8; 8192];
    let mut searched = 0;
    loop {
        if let Some(i) = buf[searched..].windows(4).position(|w| w == b"\r\n\r\n") {
            return Ok(Some(searched + i + 4));
        }
        searched = buf.len().saturating_sub(3);
        if buf.len() > MAX_HEAD_BYTES {
            return Err(HeadError::TooLarge);
        }
        match stream.read(&mut chunk) {
            Ok(0) if buf.is_empty() => return Ok(None),
            Ok(0) => return Err(HeadError::Io),
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(_) if buf.is_empty() => return Ok(None),
            Err(_) => return Err(HeadError::Io),
        }
    }
}

/// The head in `bytes` and whether the connection stays open after its answer.
fn parse_head(bytes: &[u8]) -> Result<(Head, bool), ApiError> {
    let mut headers = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut req = httparse::Request::new(&mut headers);
    match req.parse(bytes) {
        Ok(httparse::Status::Complete(_)) => {}
        Ok(httparse::Status::Partial) => {
            return Err(ApiError::bad("the request head is incomplete".to_string()));
        }
        Err(httparse::Error::TooManyHeaders) => {
            return Err(ApiError::new(
                431,
                format!("more than {MAX_HEADERS} request headers"),
            ));
        }
        Err(e) => return Err(ApiError::bad(format!("not an HTTP request: {e}"))),
    }
    let method = match req.method.unwrap_or("") {
        "GET" => Method::Get,
        "HEAD" => Method::Head,
        "POST" => Method::Post,
        m => Method::Other(m.to_string()),
    };
    let headers: Vec<(String, String)> = req
        .headers
        .iter()
        .map(|h| {
            (
                h.name.to_string(),
                String::from_utf8_lossy(h.value).trim().to_string(),
            )
        })
        .collect();
    let head = Head {
        method,
        target: req.path.unwrap_or("/").to_string(),
        headers,
    };
    let connection = head.header("Connection").unwrap_or("").to_ascii_lowercase();
    // HTTP/1.1 keeps the connection unless told otherwise; 1.0 closes unless told otherwise.
    let keep_alive = if req.version == Some(1) {
        !connection.contains("close")
    } else {
        connection.contains("keep-alive")
    };
    Ok((head, keep_alive))
}

/// The body length the head announces (0 without one); chunked bodies are refused.
fn body_length(head: &Head) -> Result<u64, ApiError> {
    if head.header("Transfer-Encoding").is_some() {
        return Err(ApiError::new(
            411,
            "chunked request bodies are not accepted: send the body with a Content-Length"
                .to_string(),
        ));
    }
    let mut length = None;
    for (_, v) in head
        .headers
        .iter()
        .filter(|(n, _)| n.eq_ignore_ascii_case("Content-Length"))
    {
        let n: u64 = v
            .parse()
            .map_err(|_| ApiError::bad(format!("Content-Length {v:?} is not a number of bytes")))?;
        if length.is_some_and(|l| l != n) {
            return Err(ApiError::bad(
                "two different Content-Length headers".to_string(),
            ));
        }
        length = Some(n);
    }
    Ok(length.unwrap_or(0))
}

/// The `length` bytes of body: first what `buf` already holds past the head, then the stream.
fn read_body(stream: &mut TcpStream, buf: &mut Vec<u8>, length: usize) -> io::Result<Vec<u8>> {
    let have = buf.len().min(length);
    let mut body: Vec<u8> = buf.drain(..have).collect();
    // The length was checked against the limit before: reserving it is bounded.
    body.reserve_exact(length - have);
    let missing = (length - have) as u64;
    let got = Read::by_ref(stream).take(missing).read_to_end(&mut body)?;
    if (got as u64) < missing {
        return Err(io::Error::new(
            io::ErrorKind::UnexpectedEof,
            "the body ended early",
        ));
    }
    Ok(body)
}

/// The reason phrase of `status`.
fn reason(status: u16) -> &'static str {
    match status {
        100 => "Continue",
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        409 => "Conflict",
        411 => "Length Required",
        413 => "Content Too Large",
        421 => "Misdirected Request",
        422 => "Unprocessable Content",
        431 => "Request Header Fields Too Large",
        500 => "Internal Server Error",
        503 => "Service Unavailable",
        _ => "",
    }
}

/// Write `answer` (without its body for HEAD).
fn write_answer(
    stream: &mut TcpStream,
    answer: &Answer,
    head_only: bool,
    keep_alive: bool,
) -> io::Result<()> {
    let mut out = format!(
        "HTTP/1.1 {} {}\r\nContent-Type: {}\r\nContent-Length: {}\r\nCache-Control: no-store\r\n\
         Connection: {}\r\n\r\n",
        answer.status,
        reason(answer.status),
        answer.content_type,
        answer.body.len(),
        if keep_alive { "keep-alive" } else { "close" }
    )
    .into_bytes();
    if !head_only {
        out.extend_from_slice(&answer.body);
    }
    stream.write_all(&out)?;
    stream.flush()
}

/// Answer `answer` and close, lingering so the client reads it.
fn refuse(mut stream: TcpStream, answer: &Answer) {
    let _ = stream.set_nonblocking(false);
    if write_answer(&mut stream, answer, false, false).is_ok() {
        linger(stream);
    }
}

/// Close the sending side, then read and drop what the client still sends (bounded by
/// [`LINGER`] and [`LINGER_BYTES`]) before closing.
fn linger(mut stream: TcpStream) {
    let _ = stream.shutdown(Shutdown::Write);
    let start = Instant::now();
    let mut chunk = [0u8; 65536];
    let mut dropped = 0u64;
    while dropped < LINGER_BYTES {
        let left = LINGER.saturating_sub(start.elapsed());
        if left.is_zero() || stream.set_read_timeout(Some(left)).is_err() {
            break;
        }
        match stream.read(&mut chunk) {
            Ok(0) | Err(_) => break,
            Ok(n) => dropped += n as u64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heads_parse_and_bodies_are_sized() {
        let (h, keep) =
            parse_head(b"POST /api/analyze?x=1 HTTP/1.1\r\nHost: a\r\nContent-Length: 12\r\n\r\n")
                .unwrap();
        assert_eq!(h.method, Method::Post);
        assert_eq!(h.target, "/api/analyze?x=1");
        assert!(keep);
        assert_eq!(body_length(&h), Ok(12));
        let (h, keep) = parse_head(b"GET / HTTP/1.0\r\n\r\n").unwrap();
        assert!(!keep);
        assert_eq!(body_length(&h), Ok(0));
        let (h, _) = parse_head(b"POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n").unwrap();
        assert_eq!(body_length(&h).unwrap_err().status, 411);
        let (h, _) = parse_head(b"POST / HTTP/1.1\r\nContent-Length: -1\r\n\r\n").unwrap();
        assert_eq!(body_length(&h).unwrap_err().status, 400);
        let (h, _) =
            parse_head(b"POST / HTTP/1.1\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\n")
                .unwrap();
        assert_eq!(body_length(&h).unwrap_err().status, 400);
        let many: String = (0..200).map(|i| format!("X-{i}: y\r\n")).collect();
        let raw = format!("GET / HTTP/1.1\r\n{many}\r\n");
        assert_eq!(parse_head(raw.as_bytes()).unwrap_err().status, 431);
        assert_eq!(
            parse_head(b"\x00\x01 nonsense\r\n\r\n").unwrap_err().status,
            400
        );
    }
}
