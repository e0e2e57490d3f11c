//! The simulator on a link: [`SimPort`], an in-process [`Port`] whose clock is the wall clock, and
//! [`PtySim`], the simulator served on a pseudo-terminal in a thread.

use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use std::path::PathBuf;

use crate::machine::grbl_sim::{
    Grbl, LaserCut, PtySim, SimConfig, SimPort, SimStats, format_laser_log,
};
use crate::machine::port::Port;
use crate::util::fsutil::write_atomic;
use crate::{Error, Result};

impl SimPort {
    /// A freshly powered simulator.
    pub fn new(cfg: SimConfig) -> Self {
        let speedup = cfg.speedup;
        SimPort {
            sim: Arc::new(Mutex::new(Grbl::new(cfg))),
            start: Instant::now(),
            speedup,
        }
    }

    fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64() * self.speedup
    }

    /// The shared simulator, for inspection after a run.
    pub fn sim(&self) -> Arc<Mutex<Grbl>> {
        self.sim.clone()
    }

    /// The laser log so far (see [`Grbl::laser_log`]).
    pub fn laser_log(&self) -> Vec<LaserCut> {
        let g = self.sim.lock().unwrap_or_else(|e| e.into_inner());
        g.laser_log().to_vec()
    }

    /// Write the laser log atomically to the configured [`SimConfig::laser_log_path`], if any
    /// (call after [`SimPort::finish`]); returns the path written.
    pub fn save_laser_log(&self) -> Result<Option<PathBuf>> {
        let g = self.sim.lock().unwrap_or_else(|e| e.into_inner());
        let Some(path) = g.config().laser_log_path.clone() else {
            return Ok(None);
        };
        write_atomic(&path, format_laser_log(g.laser_log()).as_bytes())?;
        Ok(Some(path))
    }

    /// Bring the simulator up to date and let it finish its work (at most `limit_s` simulated
    /// seconds), as the machine does after the host lets go; returns the statistics.
    pub fn finish(&self, limit_s: f64) -> SimStats {
        let now = self.now();
        let mut g = self.sim.lock().unwrap_or_else(|e| e.into_inner());
        g.advance(now);
        g.run_until_quiet(limit_s);
        g.stats()
    }
}

fn link_down() -> io::Error {
    io::Error::new(io::ErrorKind::BrokenPipe, "simulated link dropped")
}

impl Port for SimPort {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        let now = self.now();
        let mut g = self.sim.lock().unwrap_or_else(|e| e.into_inner());
        g.advance(now);
        if !g.link_up() {
            return Err(link_down());
        }
        g.host_write(now, bytes);
        Ok(())
    }

    fn read(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> io::Result<usize> {
        let deadline = Instant::now() + timeout;
        loop {
            let now = self.now();
            let next = {
                let mut g = self.sim.lock().unwrap_or_else(|e| e.into_inner());
                g.advance(now);
                if !g.link_up() {
                    return Err(link_down());
                }
                let n = g.host_read(now, buf);
                if n > 0 {
                    return Ok(n);
                }
                g.next_event_s()
            };
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(0);
            }
            let wait = match next {
                Some(t) => Duration::from_secs_f64(((t - now) / self.speedup).max(0.0)).min(left),
                None => left,
            };
            std::thread::sleep(wait.max(Duration::from_micros(20)).min(left));
        }
    }

    fn name(&self) -> String {
        "sim".to_string()
    }
}

impl PtySim {
    /// Stop serving, let the machine finish, and return the statistics.
    pub fn finish(mut self) -> SimStats {
        self.stop.store(true, Ordering::SeqCst);
        self.thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default()
    }

    /// Serve a simulator on a new pseudo-terminal pair (see [`crate::machine::grbl_sim::serve_pty`]).
    pub(super) fn serve(cfg: SimConfig) -> Result<PtySim> {
        use serialport::SerialPort;
        use std::io::{Read, Write};
        let (mut master, slave) = serialport::TTYPort::pair()
            .map_err(|e| Error::Invalid(format!("cannot create a pseudo-terminal pair: {e}")))?;
        let path = slave
            .name()
            .ok_or_else(|| Error::Invalid("pseudo-terminal has no name".into()))?;
        master
            .set_timeout(Duration::from_millis(1))
            .map_err(|e| Error::Invalid(format!("pseudo-terminal: {e}")))?;
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let speedup = cfg.speedup;
        let thread = std::thread::spawn(move || {
            let start = Instant::now();
            let mut g = Grbl::new(cfg);
            let mut buf = [0u8; 4096];
            let mut out = Vec::new();
            let mut master = Some(master);
            while !stop2.load(Ordering::SeqCst) {
                let now = start.elapsed().as_secs_f64() * speedup;
                if let Some(m) = master.as_mut() {
                    match m.read(&mut buf) {
                        Ok(n) if n > 0 => g.host_write(now, &buf[..n]),
                        _ => {}
                    }
                } else {
                    std::thread::sleep(Duration::from_millis(1));
                }
                g.advance(now);
                out.clear();
                g.host_read(now, &mut out);
                if !g.link_up() {
                    // Closing the master hangs up the terminal, as a pulled cable would.
                    master = None;
                } else if !out.is_empty()
                    && let Some(m) = master.as_mut()
                {
                    let _ = m.write_all(&out);
                }
            }
            let now = start.elapsed().as_secs_f64() * speedup;
            g.advance(now);
            g.run_until_quiet(3600.0);
            g.stats()
        });
        Ok(PtySim {
            path,
            stop,
            thread: Some(thread),
            _slave: slave,
        })
    }
}
