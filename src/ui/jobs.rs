//! Long work (design, make, send) as background jobs: each runs in its own thread with a cancel
//! flag and a progress counter the page polls; a panic in one becomes its error, not the server's.
//! Only the [`MAX_FINISHED_JOBS`] most recently finished jobs are kept (running ones always), so a
//! long session's table stays small.

use std::collections::{BTreeMap, VecDeque};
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

/// Finished jobs kept for polling; older finished ones are forgotten (a poll for one is a 404).
pub const MAX_FINISHED_JOBS: usize = 32;

/// The jobs kept: running ones and the latest finished, with the order they finished in.
#[derive(Default)]
struct Table {
    map: BTreeMap<u64, Arc<Job>>,
    /// Ids of the finished jobs in `map`, the earliest to finish first: the next to forget.
    finished: VecDeque<u64>,
}

impl Table {
    /// Note that job `id` finished, forgetting the earliest finished beyond the limit. By finish
    /// order, not id, so a long job started early is still there for its last poll.
    fn finish(&mut self, id: u64) {
        self.finished.push_back(id);
        while self.finished.len() > MAX_FINISHED_JOBS {
            if let Some(old) = self.finished.pop_front() {
                self.map.remove(&old);
            }
        }
    }
}

/// Every job of this server, by id (from 1).
#[derive(Default)]
pub struct Jobs {
    next: AtomicU64,
    table: Arc<Mutex<Table>>,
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
        self.lock().map.insert(id, job.clone());
        let table = self.table.clone();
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
            table.lock().unwrap_or_else(|e| e.into_inner()).finish(id);
        });
        id
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Table> {
        self.table.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The 404 for job `id`, saying whether it was forgotten or never started.
    pub fn not_found(&self, id: u64) -> ApiError {
        let message = if id >= 1 && id <= self.next.load(Ordering::SeqCst) {
            format!(
                "job {id} finished and was forgotten: the server keeps only the \
                 {MAX_FINISHED_JOBS} most recently finished jobs; start it again"
            )
        } else {
            format!("no job {id}: start one with design, make or send")
        };
        ApiError::new(404, message)
    }

    /// The job's state as `GET /api/job/ID` answers it.
    pub fn status(&self, id: u64) -> Option<Value> {
        let job = self.lock().map.get(&id)?.clone();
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
        match self.lock().map.get(&id) {
            Some(j) => {
                j.handle.cancel.store(true, Ordering::SeqCst);
                true
            }
            None => false,
        }
    }

    /// Ask every job to stop (the server is shutting down).
    pub fn cancel_all(&self) {
        for j in self.lock().map.values() {
            j.handle.cancel.store(true, Ordering::SeqCst);
        }
    }

    /// Whether any job is still running.
    pub fn any_running(&self) -> bool {
        self.lock().map.values().any(|j| {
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

    /// Wait until job `id` ended and the table noted it (right after its outcome is set).
    fn wait_noted(jobs: &Jobs, id: u64) {
        let t = Instant::now();
        while !jobs.lock().finished.contains(&id) {
            assert!(t.elapsed() < Duration::from_secs(10), "job {id} not noted");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn only_the_latest_finished_jobs_are_kept_and_running_ones_never_go() {
        let jobs = Jobs::default();
        let release = Arc::new(AtomicBool::new(false));
        let r = release.clone();
        let slow = jobs.start("t", move |_| {
            while !r.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(Value::Null)
        });
        let quick: Vec<u64> = (0..MAX_FINISHED_JOBS + 8)
            .map(|_| {
                let id = jobs.start("t", |_| Ok(Value::Null));
                wait_noted(&jobs, id);
                id
            })
            .collect();
        assert_eq!(jobs.lock().map.len(), MAX_FINISHED_JOBS + 1);
        // The oldest job is still running: kept, and cancellable.
        assert_eq!(jobs.status(slow).unwrap()["state"], "running");
        for id in &quick[..8] {
            assert!(jobs.status(*id).is_none(), "job {id} kept");
            assert!(!jobs.cancel(*id));
            let e = jobs.not_found(*id);
            assert_eq!(e.status, 404);
            assert!(e.message.contains("forgotten"), "{}", e.message);
        }
        for id in &quick[8..] {
            assert_eq!(jobs.status(*id).unwrap()["state"], "done");
        }
        // Finished last, the long job is the newest finished: the earliest kept quick one goes.
        release.store(true, Ordering::SeqCst);
        wait_noted(&jobs, slow);
        assert_eq!(jobs.status(slow).unwrap()["state"], "done");
        assert!(jobs.status(quick[8]).is_none());
        assert!(jobs.status(quick[9]).is_some());
        let never = jobs.not_found(999);
        assert!(never.message.starts_with("no job 999"), "{}", never.message);
    }
}
