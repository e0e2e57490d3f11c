//! Stage timings and peak memory, printed by `--timings`.

use std::time::{Duration, Instant};

/// Wall time of each named stage, in the order they ran.
#[derive(Debug, Clone, Default)]
pub struct Timings {
    stages: Vec<(String, Duration)>,
    last: Option<Instant>,
}

impl Timings {
    /// Start timing now.
    pub fn start() -> Self {
        Timings {
            stages: Vec::new(),
            last: Some(Instant::now()),
        }
    }

    /// Close the current stage under `name` and start the next one.
    pub fn lap(&mut self, name: &str) {
        let now = Instant::now();
        let since = self.last.map_or(Duration::ZERO, |t| now - t);
        self.stages.push((name.to_string(), since));
        self.last = Some(now);
    }

    /// The stages recorded so far.
    pub fn stages(&self) -> &[(String, Duration)] {
        &self.stages
    }

    /// Sum of all stages.
    pub fn total(&self) -> Duration {
        self.stages.iter().map(|s| s.1).sum()
    }

    /// A few lines: each stage in ms, the total, and the process's peak memory where known.
    pub fn render(&self) -> String {
        let mut s = String::new();
        for (name, d) in &self.stages {
            s += &format!("  {name:<24} {:>10.1} ms\n", d.as_secs_f64() * 1e3);
        }
        s += &format!(
            "  {:<24} {:>10.1} ms\n",
            "total",
            self.total().as_secs_f64() * 1e3
        );
        if let Some(kb) = peak_rss_kib() {
            s += &format!("  {:<24} {:>10.1} MiB\n", "peak memory", kb as f64 / 1024.0);
        }
        s
    }
}

/// Peak resident memory of this process (KiB), from /proc on Linux; `None` elsewhere.
pub fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
