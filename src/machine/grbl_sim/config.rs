//! The simulator's configuration: GRBL 1.1's default settings, the settings a machine profile asks
//! for, and the `key=value` options (fault injection among them) that adjust them.

use std::collections::BTreeMap;

use crate::machine::Machine;
use crate::machine::OriginCorner;
use crate::machine::grbl_sim::{Faults, SimConfig};
use crate::{Error, Result};

impl Default for SimConfig {
    fn default() -> Self {
        // GRBL 1.1 defaults, with laser mode, soft limits and homing on and Bf in status reports.
        let settings: BTreeMap<u16, f64> = [
            (0, 10.0),
            (1, 25.0),
            (2, 0.0),
            (3, 0.0),
            (4, 0.0),
            (5, 0.0),
            (6, 0.0),
            (10, 3.0),
            (11, 0.010),
            (12, 0.002),
            (13, 0.0),
            (20, 1.0),
            (21, 0.0),
            (22, 1.0),
            (23, 0.0),
            (24, 25.0),
            (25, 500.0),
            (26, 250.0),
            (27, 1.0),
            (30, 1000.0),
            (31, 0.0),
            (32, 1.0),
            (100, 80.0),
            (101, 80.0),
            (102, 250.0),
            (110, 6000.0),
            (111, 6000.0),
            (112, 500.0),
            (120, 1000.0),
            (121, 1000.0),
            (122, 10.0),
            (130, 400.0),
            (131, 400.0),
            (132, 200.0),
        ]
        .into_iter()
        .collect();
        SimConfig {
            baud: 115_200,
            speedup: 1.0,
            motion_speedup: 1.0,
            rx_buffer_bytes: 128,
            planner_blocks: 15,
            origin: OriginCorner::LowerLeft,
            settings,
            faults: Faults::default(),
            laser_log_path: None,
        }
    }
}

impl SimConfig {
    /// A simulator set up as `machine` should be: $30, $32, rates, acceleration, travel, baud.
    pub fn for_machine(machine: &Machine) -> Self {
        let mut c = SimConfig {
            baud: machine.baud,
            origin: machine.origin,
            ..SimConfig::default()
        };
        c.rx_buffer_bytes = machine.rx_buffer_bytes;
        let s = &mut c.settings;
        s.insert(30, machine.s_max);
        s.insert(
            32,
            if machine.laser_mode_required {
                1.0
            } else {
                0.0
            },
        );
        s.insert(110, machine.max_feed_mm_min);
        s.insert(111, machine.max_feed_mm_min);
        s.insert(120, machine.acceleration_mm_s2);
        s.insert(121, machine.acceleration_mm_s2);
        s.insert(130, machine.bed.width_mm);
        s.insert(131, machine.bed.height_mm);
        c
    }

    /// Apply one `key=value` option: `speedup=F`, `motion-speedup=F`, `baud=N`, `set=N:V` (a `$`
    /// setting), `drop-after=BYTES`, `delay-ok=LINE:SECONDS`, `lose-ok=LINE`, `stall=LINE`, `garble=LINE`,
    /// `error=LINE:CODE`, `alarm=LINE:CODE`, `laser-log=PATH` (the laser log written at the end of
    /// the run, see [`crate::machine::grbl_sim::SimPort::save_laser_log`]).
    pub fn apply(&mut self, opt: &str) -> Result<()> {
        let bad = || {
            Error::Invalid(format!(
                "simulator option '{opt}' is not KEY=VALUE with a known key and number(s)"
            ))
        };
        let (key, val) = opt.split_once('=').ok_or_else(bad)?;
        let pair = |v: &str| -> Result<(f64, f64)> {
            let (a, b) = v.split_once(':').ok_or_else(bad)?;
            Ok((
                a.trim().parse().map_err(|_| bad())?,
                b.trim().parse().map_err(|_| bad())?,
            ))
        };
        let one = |v: &str| -> Result<f64> { v.trim().parse().map_err(|_| bad()) };
        match key.trim() {
            "laser-log" if !val.trim().is_empty() => {
                self.laser_log_path = Some(std::path::PathBuf::from(val.trim()))
            }
            "speedup" => self.speedup = one(val)?,
            "motion-speedup" => self.motion_speedup = one(val)?,
            "baud" => self.baud = one(val)? as u32,
            "set" => {
                let (n, v) = pair(val)?;
                self.settings.insert(n as u16, v);
            }
            "drop-after" => self.faults.drop_link_after_bytes = Some(one(val)? as u64),
            "delay-ok" => {
                let (l, s) = pair(val)?;
                self.faults.delay_ok = Some((l as u64, s));
            }
            "lose-ok" => self.faults.lose_ok_at_line = Some(one(val)? as u64),
            "stall" => self.faults.stall_at_line = Some(one(val)? as u64),
            "garble" => self.faults.garble_reply_at_line = Some(one(val)? as u64),
            "error" => {
                let (l, c) = pair(val)?;
                self.faults.error_at_line = Some((l as u64, c as u32));
            }
            "alarm" => {
                let (l, c) = pair(val)?;
                self.faults.alarm_at_line = Some((l as u64, c as u32));
            }
            _ => return Err(bad()),
        }
        if !(self.speedup > 0.0 && self.motion_speedup > 0.0 && self.baud > 0) {
            return Err(bad());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::machine::grbl_sim::SimConfig;

    #[test]
    fn faults_options_parse() {
        let mut c = SimConfig::default();
        for o in [
            "drop-after=100",
            "delay-ok=3:2.5",
            "lose-ok=4",
            "garble=5",
            "error=6:20",
            "alarm=7:1",
            "set=32:0",
            "speedup=10",
            "laser-log=out/cuts.txt",
        ] {
            c.apply(o).unwrap();
        }
        assert_eq!(c.faults.delay_ok, Some((3, 2.5)));
        assert_eq!(c.settings[&32], 0.0);
        assert_eq!(c.laser_log_path, Some("out/cuts.txt".into()));
        assert!(c.apply("laser-log=").is_err());
        assert!(c.apply("nope=1").is_err());
        assert!(c.apply("speedup=-1").is_err());
    }
}
