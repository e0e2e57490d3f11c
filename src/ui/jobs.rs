//! Long work (design, make, send) as background jobs: each runs in its own thread with a cancel
//! flag and a progress counter the page polls; a panic in one becomes its error, not the server's.

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use serde::Serialize;
use serde_json::Value;

use crate::ui::request::ApiError;

/// Where a job is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    /// Still working.
    Running,
    /// Finished with a result.
    Done,
    /// Finished with an error.
    Failed,
    /// Stopped on request.
    Cancelled,
}

/// What a job's thread sees: the cancel flag and the progress it reports.
pub struct JobHandle {
    cancel: Arc<AtomicBool>,
    done: AtomicU64,
    total: AtomicU64,
    stage: Mutex<String>,
}

impl JobHandle {
    /// Whether cancelling was asked for.
    pub fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::SeqCst)
    }
    /// The flag itself, for library calls that watch one (the streamer's interrupt).
    pub fn cancel_flag(&self) -> Arc<AtomicBool> {
        self.cancel.clone()
    }
    /// `done` of `total` units (lines, stages) finished.
    pub fn progress(&self, done: u64, total: u64) {
        self.total.store(total, Ordering::SeqCst);
        self.done.store(done, Ordering::SeqCst);
    }
    /// The stage now running, shown beside the bar.
    pub fn stage(&self, name: &str) {
        *self.stage.lock().unwrap_or_else(|e| e.into_inner()) = name.to_string();
    }
}

/// One job: its handle and how it ended.
struct Job {
    kind: &'static str,
    handle: Arc<JobHandle>,
    outcome: Mutex<Option<(JobState, Value)>>,
}

/// Every job of this server, by id (from 1).
#[derive(Default)]
pub struct Jobs {
    next: AtomicU64,
    map: Mutex<BTreeMap<u64, Arc<Job>>>,
}

/// What a job function returns: its result object, or an error for the page.
pub type JobResult = std::result::Result<Value, ApiError>;

impl Jobs {
    /// Start `work` in a thread as a job of `kind`; returns its id.
    pub fn start<F>(&self, kind: &'static str, work: F) -> u64
    where
        F: FnOnce(&JobHandle) -> JobResult + Send + 'static,
    {
        let id = self.next.fetch_add(1, Ordering::SeqCst) + 1;
        let job = Arc::new(Job {
            kind,
            handle: Arc::new(JobHandle {
                cancel: Arc::new(AtomicBool::new(false)),
                done: AtomicU64::new(0),
                total: AtomicU64::new(0),
                stage: Mutex::new(String::new()),
            }),
            outcome: Mutex::new(None),
        });
        self.lock().insert(id, job.clone());
        std::thread::spawn(move || {
            let handle = job.handle.clone();
            let got = catch_unwind(AssertUnwindSafe(|| work(&handle)));
            let outcome = match got {
                _ if handle.cancelled() => (JobState::Cancelled, Value::Null),
                Ok(Ok(v)) => (JobState::Done, v),
                Ok(Err(e)) => (JobState::Failed, failure(e)),
                Err(p) => (
                    JobState::Failed,
                    failure(ApiError::new(500, panic_text(&*p))),
                ),
            };
            *job.outcome.lock().unwrap_or_else(|e| e.into_inner()) = Some(outcome);
        });
        id
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<u64, Arc<Job>>> {
        self.map.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The job's state as `GET /api/job/ID` answers it.
    pub fn status(&self, id: u64) -> Option<Value> {
        let job = self.lock().get(&id)?.clone();
        let h = &job.handle;
        let outcome = job
            .outcome
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        let (state, value) = outcome.unwrap_or((JobState::Running, Value::Null));
        let mut o = serde_json::json!({
            "job": id,
            "kind": job.kind,
            "state": state,
            "progress": {
                "done": h.done.load(Ordering::SeqCst),
                "total": h.total.load(Ordering::SeqCst),
                "stage": h.stage.lock().unwrap_or_else(|e| e.into_inner()).clone(),
            },
        });
        match state {
            JobState::Done => o["result"] = value,
            JobState::Failed => {
                o["error"] = value["error"].clone();
                o["status"] = value["status"].clone();
            }
            _ => {}
        }
        Some(o)
    }

    /// Ask job `id` to stop; false when there is no such job.
    pub fn cancel(&self, id: u64) -> bool {
        match self.lock().get(&id) {
            Some(j) => {
                j.handle.cancel.store(true, Ordering::SeqCst);
                true
            }
            None => false,
        }
    }

    /// Ask every job to stop (the server is shutting down).
    pub fn cancel_all(&self) {
        for j in self.lock().values() {
            j.handle.cancel.store(true, Ordering::SeqCst);
        }
    }

    /// Whether any job is still running.
    pub fn any_running(&self) -> bool {
        self.lock().values().any(|j| {
            j.outcome
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .is_none()
        })
    }
}

/// How a failed job tells its error: the message and the HTTP status it would have had (422 for
/// a request the library cannot meet).
fn failure(e: ApiError) -> Value {
    serde_json::json!({ "error": e.message, "status": e.status })
}

/// The message of a panic payload.
pub fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    let what = p
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    format!("internal error (a bug in buoyant, please report it): {what}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn wait(jobs: &Jobs, id: u64) -> Value {
        let t = Instant::now();
        loop {
            let s = jobs.status(id).unwrap();
            if s["state"] != "running" || t.elapsed() > Duration::from_secs(10) {
                return s;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    #[test]
    fn jobs_end_done_failed_cancelled_or_panicked() {
        let jobs = Jobs::default();
        let ok = jobs.start("t", |h| {
            h.progress(1, 2);
            Ok(serde_json::json!({"x": 1}))
        });
        let s = wait(&jobs, ok);
        assert_eq!(s["state"], "done");
        assert_eq!(s["result"]["x"], 1);
        assert_eq!(s["progress"]["total"], 2);
        let bad = jobs.start("t", |_| Err(ApiError::bad("nope")));
        let s = wait(&jobs, bad);
        assert_eq!((&s["error"], &s["status"]), (&"nope".into(), &400.into()));
        let boom = jobs.start("t", |_| panic!("kaboom"));
        let s = wait(&jobs, boom);
        assert_eq!(s["state"], "failed");
        assert!(s["error"].as_str().unwrap().contains("kaboom"));
        let slow = jobs.start("t", |h| {
            while !h.cancelled() {
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(Value::Null)
        });
        assert!(jobs.cancel(slow));
        assert_eq!(wait(&jobs, slow)["state"], "cancelled");
        assert!(!jobs.cancel(999));
        assert!(jobs.status(999).is_none());
        assert!(!jobs.any_running());
    }
}
