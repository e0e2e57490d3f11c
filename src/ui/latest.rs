//! "Latest wins" per page: a preview overtaken by a newer one of the same kind from the same
//! client skips its heavy part (409), while another tab's previews never overtake it. Clients name
//! themselves in the [`CLIENT_HEADER`] header; requests without one share one anonymous client.

use std::sync::Mutex;

use crate::ui::request::ApiError;

/// The header in which the page sends the id it drew at load.
pub const CLIENT_HEADER: &str = "X-Buoyant-Client";

/// Clients remembered; beyond it the one idle longest is forgotten (its next request starts anew).
pub const MAX_CLIENTS: usize = 64;

/// Longest client id accepted (characters).
const MAX_CLIENT_ID: usize = 64;

/// Preview kinds with a "latest wins" counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preview {
    /// `POST /api/analyze`.
    Analyze = 0,
    /// `POST /api/feasibility`.
    Feasibility = 1,
    /// `POST /api/explore`.
    Explore = 2,
}

/// One preview request's place in its client's line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ticket {
    client: String,
    /// Its kind.
    pub kind: Preview,
    n: u64,
}

/// The latest request numbers of one client.
struct Client {
    id: String,
    latest: [u64; 3],
    /// The number of its newest request of any kind: the least is the one idle longest.
    used: u64,
}

/// The latest request per (client, kind), for at most [`MAX_CLIENTS`] clients.
#[derive(Default)]
pub struct Latest {
    inner: Mutex<Inner>,
}

/// The numbers handed out and the clients' latest ones.
#[derive(Default)]
struct Inner {
    /// The last number handed out (numbers are unique across clients).
    next: u64,
    /// A short list: a scan is cheaper than a map at this size.
    clients: Vec<Client>,
}

impl Latest {
    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A new request of `kind` from `client`: the latest of that client and kind from now on.
    pub fn begin(&self, client: &str, kind: Preview) -> Ticket {
        let mut g = self.lock();
        g.next += 1;
        let n = g.next;
        match g.clients.iter_mut().find(|c| c.id == client) {
            Some(c) => {
                c.latest[kind as usize] = n;
                c.used = n;
            }
            None => {
                if g.clients.len() >= MAX_CLIENTS
                    && let Some(i) = (0..g.clients.len()).min_by_key(|&i| g.clients[i].used)
                {
                    g.clients.swap_remove(i);
                }
                let mut latest = [0; 3];
                latest[kind as usize] = n;
                g.clients.push(Client {
                    id: client.to_string(),
                    latest,
                    used: n,
                });
            }
        }
        Ticket {
            client: client.to_string(),
            kind,
            n,
        }
    }

    /// The latest request of `kind` from `client` so far (number 0 when there was none), to
    /// watch for a newer one.
    pub fn now(&self, client: &str, kind: Preview) -> Ticket {
        let g = self.lock();
        let n = g
            .clients
            .iter()
            .find(|c| c.id == client)
            .map_or(0, |c| c.latest[kind as usize]);
        Ticket {
            client: client.to_string(),
            kind,
            n,
        }
    }

    /// Whether a newer request of the ticket's kind came from its client. A forgotten client's
    /// request was its latest (a newer one would have brought the client back).
    pub fn superseded(&self, t: &Ticket) -> bool {
        self.lock()
            .clients
            .iter()
            .find(|c| c.id == t.client)
            .is_some_and(|c| c.latest[t.kind as usize] != t.n)
    }
}

/// The client id of a request's header: the empty (anonymous) id without one, else 1 to 64
/// letters, digits, `-` or `_` (it is only compared, but a bounded one keeps the table small).
pub fn client_id(header: Option<&str>) -> Result<String, ApiError> {
    let Some(id) = header else {
        return Ok(String::new());
    };
    let ok = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
    if id.is_empty() || id.len() > MAX_CLIENT_ID || !id.chars().all(ok) {
        return Err(ApiError::bad(format!(
            "{CLIENT_HEADER} {id:?} must be 1 to {MAX_CLIENT_ID} letters, digits, '-' or '_' \
             (the page draws one at load; leave the header out to share the anonymous one)"
        )));
    }
    Ok(id.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clients_do_not_supersede_each_other() {
        let l = Latest::default();
        let a1 = l.begin("a", Preview::Feasibility);
        let b1 = l.begin("b", Preview::Feasibility);
        assert!(!l.superseded(&a1), "another tab's request overtook a");
        let a2 = l.begin("a", Preview::Feasibility);
        assert!(l.superseded(&a1));
        assert!(!l.superseded(&a2) && !l.superseded(&b1));
        // Kinds are separate lines too.
        let a3 = l.begin("a", Preview::Analyze);
        assert!(!l.superseded(&a2) && !l.superseded(&a3));
        // The sweep watches its client's feasibility line only.
        let watch = l.now("a", Preview::Feasibility);
        l.begin("b", Preview::Feasibility);
        assert!(!l.superseded(&watch));
        l.begin("a", Preview::Feasibility);
        assert!(l.superseded(&watch));
    }

    #[test]
    fn the_client_idle_longest_is_forgotten_beyond_the_limit() {
        let l = Latest::default();
        let first = l.begin("c0", Preview::Analyze);
        let kept = l.begin("c1", Preview::Analyze);
        for i in 2..=MAX_CLIENTS {
            l.begin(&format!("c{i}"), Preview::Analyze);
        }
        assert_eq!(l.lock().clients.len(), MAX_CLIENTS);
        assert!(l.lock().clients.iter().all(|c| c.id != "c0"), "c0 kept");
        assert!(l.lock().clients.iter().any(|c| c.id == "c1"));
        // A forgotten client's request in flight was its latest: still answered.
        assert!(!l.superseded(&first));
        assert!(!l.superseded(&kept));
        assert_eq!(l.now("c0", Preview::Analyze).n, 0);
    }

    #[test]
    fn client_ids_are_short_plain_words_or_absent() {
        assert_eq!(client_id(None).unwrap(), "");
        assert_eq!(client_id(Some("k3-x_9")).unwrap(), "k3-x_9");
        for bad in ["", "a b", "a/b", &"x".repeat(65), "é"] {
            let e = client_id(Some(bad)).unwrap_err();
            assert_eq!(e.status, 400, "{bad:?}");
            assert!(e.message.contains(CLIENT_HEADER), "{}", e.message);
        }
    }
}
