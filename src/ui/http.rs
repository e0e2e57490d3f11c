//! One request: admitted from its head (host, origin, client, body size), routed, answered; a
//! panic in a handler becomes a 500 answer and the server goes on.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

use crate::ui::State;
use crate::ui::jobs::panic_text;
use crate::ui::latest::{CLIENT_HEADER, client_id};
use crate::ui::request::ApiError;
use crate::ui::server::{Answer, Head, Method, Service};
use crate::ui::{api, work};

/// Largest JSON body (bytes): the page's requests are a few hundred bytes.
const MAX_JSON_BYTES: u64 = 1 << 20;

/// The page, embedded at build time.
const PAGE: &[(&str, &str, &str)] = &[
    (
        "/",
        "text/html; charset=utf-8",
        include_str!("page/index.html"),
    ),
    (
        "/app.js",
        "text/javascript; charset=utf-8",
        include_str!("page/app.js"),
    ),
    (
        "/view.js",
        "text/javascript; charset=utf-8",
        include_str!("page/view.js"),
    ),
    (
        "/draw.js",
        "text/javascript; charset=utf-8",
        include_str!("page/draw.js"),
    ),
    (
        "/style.css",
        "text/css; charset=utf-8",
        include_str!("page/style.css"),
    ),
];

/// Refuse requests another web page could make the user's browser send. A `Host` other than the
/// server's own name is DNS rebinding (a foreign site's name pointed at 127.0.0.1, reading the
/// model and jobs); an `Origin` other than the page's own is a foreign site posting (uploading,
/// starting designs), which browsers send even in `no-cors` mode. Clients that are not browsers
/// send no `Origin`.
fn check_origin(req: &Head, port: u16, listen: std::net::IpAddr) -> Result<(), ApiError> {
    let host = req.header("Host").unwrap_or("");
    let own = [
        format!("127.0.0.1:{port}"),
        format!("localhost:{port}"),
        format!("[::1]:{port}"),
        match listen {
            std::net::IpAddr::V6(ip) => format!("[{ip}]:{port}"),
            std::net::IpAddr::V4(ip) => format!("{ip}:{port}"),
        },
    ];
    // Listening on every interface (`--listen 0.0.0.0`, warned about) the names users type are
    // unknown; the Origin check below still holds.
    if !listen.is_unspecified() && !own.iter().any(|o| o.eq_ignore_ascii_case(host)) {
        return Err(ApiError::new(
            421,
            format!(
                "this server answers only to http://127.0.0.1:{port}/ (the request was for host {host:?}); \
                 open the address `buoyant ui` printed"
            ),
        ));
    }
    if let Some(origin) = req.header("Origin")
        && !origin.eq_ignore_ascii_case(&format!("http://{host}"))
    {
        return Err(ApiError::new(
            403,
            format!(
                "requests from another site ({origin}) are refused: use the page at http://{host}/"
            ),
        ));
    }
    Ok(())
}

/// The page and its API as the server's [`Service`].
pub(super) struct App(pub(super) Arc<State>);

impl Service for App {
    fn admit(&self, head: &Head, length: u64) -> Result<String, ApiError> {
        admit(&self.0, head, length)
    }
    fn answer(&self, head: &Head, client: &str, body: &[u8]) -> Answer {
        answer(&self.0, head, client, body)
    }
}

/// Check a request before its body is read: its `Host` and `Origin`, its client id, and that
/// the `length` (bytes) its head announces is within the endpoint's limit (413 otherwise, from
/// the length alone). The client id on success.
fn admit(state: &Arc<State>, head: &Head, length: u64) -> Result<String, ApiError> {
    check_origin(head, state.port, state.opts.listen)?;
    let client = client_id(head.header(CLIENT_HEADER))?;
    let limit = if path_of(head) == "/api/upload" {
        state.opts.max_upload_bytes
    } else {
        MAX_JSON_BYTES
    };
    if length > limit {
        return Err(ApiError::new(
            413,
            format!(
                "the request body ({}) is larger than the {} limit{}",
                human_bytes(length),
                human_bytes(limit),
                if limit == MAX_JSON_BYTES {
                    ""
                } else {
                    "; decimate the mesh or start the server with a larger --max-upload (MB)"
                }
            ),
        ));
    }
    Ok(client)
}

/// The path of the request target (without its query).
fn path_of(head: &Head) -> &str {
    head.target.split('?').next().unwrap_or("")
}

/// The answer to an admitted request with its `body`; a panic in a handler becomes a 500.
fn answer(state: &Arc<State>, head: &Head, client: &str, body: &[u8]) -> Answer {
    // HEAD is answered as GET; the server leaves the body out.
    let method = match head.method {
        Method::Head => Method::Get,
        ref m => m.clone(),
    };
    catch_unwind(AssertUnwindSafe(|| {
        route(state, &method, path_of(head), client, body)
    }))
    .unwrap_or_else(|p| Answer::error(&ApiError::new(500, panic_text(&*p))))
}

/// "64 MiB", "1 MiB", "512 KiB".
fn human_bytes(n: u64) -> String {
    if n >= 1 << 30 {
        format!("{:.1} GiB", n as f64 / (1u64 << 30) as f64)
    } else if n >= 1 << 20 && n.is_multiple_of(1 << 20) {
        format!("{} MiB", n >> 20)
    } else if n >= 1 << 20 {
        format!("{:.1} MiB", n as f64 / (1u64 << 20) as f64)
    } else if n >= 1 << 10 {
        format!("{:.0} KiB", n as f64 / 1024.0)
    } else {
        format!("{n} bytes")
    }
}

/// The answer to `method path` with `body` from `client` (its latest previews win).
fn route(state: &Arc<State>, method: &Method, path: &str, client: &str, body: &[u8]) -> Answer {
    if *method == Method::Get
        && let Some((_, ctype, text)) = PAGE.iter().find(|(p, _, _)| *p == path)
    {
        return Answer::bytes(ctype, text.as_bytes().to_vec());
    }
    let got = match (method, path) {
        (Method::Get, "/api/mesh") => api::mesh(state),
        (Method::Post, "/api/upload") => api::upload(state, body),
        (Method::Post, "/api/analyze") => api::analyze(state, client, body),
        (Method::Post, "/api/feasibility") => api::feasibility(state, client, body),
        (Method::Post, "/api/explore") => api::explore(state, client, body),
        (Method::Post, "/api/orientations") => api::orientations(state, body),
        (Method::Post, "/api/design") => work::design(state, body),
        (Method::Post, "/api/make") => work::make(state, body),
        (Method::Post, "/api/send") => work::send(state, body),
        (Method::Get, p) if p.starts_with("/api/sheet/") => {
            return match sheet_number(p).and_then(|n| work::sheet_svg(state, n)) {
                Ok(svg) => Answer::bytes("image/svg+xml", svg),
                Err(e) => Answer::error(&e),
            };
        }
        (Method::Get, p) if p.starts_with("/api/job/") => job_number(p, "").and_then(|id| {
            state
                .jobs
                .status(id)
                .ok_or_else(|| state.jobs.not_found(id))
        }),
        (Method::Post, p) if p.starts_with("/api/job/") && p.ends_with("/cancel") => {
            job_number(p, "/cancel").and_then(|id| {
                if state.jobs.cancel(id) {
                    Ok(serde_json::json!({ "job": id, "cancelling": true }))
                } else {
                    Err(state.jobs.not_found(id))
                }
            })
        }
        _ => Err(ApiError::new(
            404,
            format!(
                "no {method} {path} here: the page is GET /, the API is under /api/ (mesh, \
                 upload, analyze, feasibility, explore, orientations, design, make, send, job/ID, \
                 sheet/N.svg)"
            ),
        )),
    };
    match got {
        Ok(v) => Answer::json(200, &v),
        Err(e) => Answer::error(&e),
    }
}

/// N of `/api/sheet/N.svg`: a number, never a path.
fn sheet_number(path: &str) -> Result<usize, ApiError> {
    let bad = || {
        ApiError::bad(format!(
            "{path}: ask for a sheet by its number, /api/sheet/1.svg for the first"
        ))
    };
    let n = path
        .strip_prefix("/api/sheet/")
        .and_then(|s| s.strip_suffix(".svg"))
        .ok_or_else(bad)?;
    if n.is_empty() || !n.bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad());
    }
    n.parse().map_err(|_| bad())
}

/// ID of `/api/job/ID{suffix}`.
fn job_number(path: &str, suffix: &str) -> Result<u64, ApiError> {
    let id = path
        .strip_prefix("/api/job/")
        .and_then(|s| s.strip_suffix(suffix))
        .unwrap_or("");
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(ApiError::bad(format!(
            "{path}: a job is named by the number design, make or send answered, e.g. /api/job/1"
        )));
    }
    id.parse()
        .map_err(|_| ApiError::bad(format!("{path}: job number too large")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sheet_and_job_numbers_are_numbers_only() {
        assert_eq!(sheet_number("/api/sheet/2.svg"), Ok(2));
        for p in [
            "/api/sheet/../../etc/passwd",
            "/api/sheet/1.svg/../x.svg",
            "/api/sheet/-1.svg",
            "/api/sheet/.svg",
            "/api/sheet/%2e%2e.svg",
        ] {
            assert_eq!(sheet_number(p).unwrap_err().status, 400, "{p}");
        }
        assert_eq!(job_number("/api/job/7", ""), Ok(7));
        assert_eq!(job_number("/api/job/7/cancel", "/cancel"), Ok(7));
        assert!(job_number("/api/job/x", "").is_err());
        assert!(job_number("/api/job/99999999999999999999999", "").is_err());
    }

    #[test]
    fn sizes_read_as_people_write_them() {
        assert_eq!(human_bytes(64 << 20), "64 MiB");
        assert_eq!(human_bytes(1 << 20), "1 MiB");
        assert_eq!(human_bytes(512), "512 bytes");
        assert_eq!(human_bytes(3 << 19), "1.5 MiB");
        assert_eq!(human_bytes(100_000_000_000), "93.1 GiB");
    }
}
