//! The byte link to a controller: a small trait with two implementations, the real serial port here
//! and the simulated GRBL in [`crate::machine::grbl_sim`]; plus listing the serial ports a machine has.

use std::io::{self, Read, Write};
use std::path::Path;
use std::time::Duration;

use crate::{Error, Result};

/// A bidirectional byte link to a GRBL controller.
pub trait Port: Send {
    /// Send all of `bytes`.
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Append whatever arrives within `timeout` to `buf`; `Ok(0)` when nothing arrived. An error
    /// means the link is gone.
    fn read(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> io::Result<usize>;
    /// Human name of the link (device path or `sim`).
    fn name(&self) -> String;
}

/// A real serial device (USB serial adapter, pseudo-terminal) through the `serialport` crate.
pub struct SerialDevice {
    inner: Box<dyn serialport::SerialPort>,
    path: String,
}

/// Open the serial device at `path` at `baud`, 8N1, no flow control. DTR/RTS are set best-effort,
/// so pseudo-terminals (which refuse them) work.
pub fn open_serial(path: &str, baud: u32) -> Result<SerialDevice> {
    let mut inner = serialport::new(path, baud)
        .timeout(Duration::from_millis(100))
        .dtr_on_open(true)
        .open()
        .map_err(|e| Error::Port {
            port: path.to_string(),
            message: e.to_string(),
        })?;
    // A failure here is normal on pseudo-terminals and harmless on real adapters.
    let _ = inner.write_request_to_send(true);
    Ok(SerialDevice {
        inner,
        path: path.to_string(),
    })
}

impl Port for SerialDevice {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        let _ = self.inner.set_timeout(Duration::from_secs(2));
        self.inner.write_all(bytes)?;
        self.inner.flush().or_else(|e| {
            // tcdrain is not supported everywhere; data is still on its way.
            if e.kind() == io::ErrorKind::Unsupported {
                Ok(())
            } else {
                Err(e)
            }
        })
    }

    fn read(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> io::Result<usize> {
        let _ = self
            .inner
            .set_timeout(timeout.max(Duration::from_millis(1)));
        let mut chunk = [0u8; 1024];
        match self.inner.read(&mut chunk) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "serial port closed",
            )),
            Ok(n) => {
                buf.extend_from_slice(&chunk[..n]);
                Ok(n)
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }

    fn name(&self) -> String {
        self.path.clone()
    }
}

/// A serial port found on this machine.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortInfo {
    /// Device path, e.g. `/dev/ttyUSB0`.
    pub path: String,
    /// Kernel driver, e.g. `ch341-uart`.
    pub driver: String,
    /// USB `vendor:product` and product name, for USB adapters.
    pub usb: Option<String>,
}

/// Serial ports listed in `/sys/class/tty` (no libudev needed).
pub fn list_ports() -> Vec<PortInfo> {
    list_ports_in(Path::new("/sys/class/tty"))
}

/// Serial ports under a sysfs `tty` class folder: entries backed by a device, skipping legacy
/// `ttyS` ports whose UART type is unknown (0), which every PC lists whether present or not.
pub fn list_ports_in(class_dir: &Path) -> Vec<PortInfo> {
    let Ok(entries) = std::fs::read_dir(class_dir) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let dir = e.path();
        let device = dir.join("device");
        if !device.exists() {
            continue;
        }
        if name.starts_with("ttyS") {
            let t = std::fs::read_to_string(dir.join("type")).unwrap_or_default();
            if t.trim() == "0" || t.trim().is_empty() {
                continue;
            }
        }
        let driver = std::fs::read_link(device.join("driver"))
            .ok()
            .and_then(|p| p.file_name().map(|s| s.to_string_lossy().into_owned()))
            .unwrap_or_default();
        let usb = usb_description(&device);
        out.push(PortInfo {
            path: format!("/dev/{name}"),
            driver,
            usb,
        });
    }
    out.sort_by(|a, b| a.path.cmp(&b.path));
    out
}

/// Walk up from a tty's device to the USB device that holds `idVendor`.
fn usb_description(device: &Path) -> Option<String> {
    let mut p = std::fs::canonicalize(device).ok()?;
    for _ in 0..4 {
        let vid = std::fs::read_to_string(p.join("idVendor"));
        if let Ok(vid) = vid {
            let pid = std::fs::read_to_string(p.join("idProduct")).unwrap_or_default();
            let product = std::fs::read_to_string(p.join("product")).unwrap_or_default();
            let mut s = format!("{}:{}", vid.trim(), pid.trim());
            if !product.trim().is_empty() {
                s += &format!(" {}", product.trim());
            }
            return Some(s);
        }
        p = p.parent()?.to_path_buf();
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_usb_and_skips_phantom_uarts() {
        let d = tempfile::tempdir().unwrap();
        let root = d.path();
        // A fake sysfs: a USB adapter, a phantom ttyS0 (type 0) and a virtual console without device.
        let usbdev = root.join("devices/usb1/1-1");
        let iface = usbdev.join("1-1:1.0/ttyUSB0");
        std::fs::create_dir_all(&iface).unwrap();
        std::fs::write(usbdev.join("idVendor"), "1a86\n").unwrap();
        std::fs::write(usbdev.join("idProduct"), "7523\n").unwrap();
        std::fs::write(usbdev.join("product"), "USB Serial\n").unwrap();
        let drv = root.join("bus/usb-serial/drivers/ch341-uart");
        std::fs::create_dir_all(&drv).unwrap();
        std::os::unix::fs::symlink(&drv, iface.join("driver")).unwrap();
        let class = root.join("class/tty");
        std::fs::create_dir_all(class.join("ttyUSB0")).unwrap();
        std::os::unix::fs::symlink(&iface, class.join("ttyUSB0/device")).unwrap();
        let plat = root.join("devices/platform/serial8250");
        std::fs::create_dir_all(&plat).unwrap();
        std::fs::create_dir_all(class.join("ttyS0")).unwrap();
        std::os::unix::fs::symlink(&plat, class.join("ttyS0/device")).unwrap();
        std::fs::write(class.join("ttyS0/type"), "0\n").unwrap();
        std::fs::create_dir_all(class.join("tty1")).unwrap();
        let ports = list_ports_in(&class);
        assert_eq!(ports.len(), 1, "{ports:?}");
        assert_eq!(ports[0].path, "/dev/ttyUSB0");
        assert_eq!(ports[0].driver, "ch341-uart");
        assert_eq!(ports[0].usb.as_deref(), Some("1a86:7523 USB Serial"));
    }

    #[test]
    fn opening_a_missing_device_names_it() {
        let e = open_serial("/dev/does-not-exist-buoyant", 115200)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("/dev/does-not-exist-buoyant"), "{e}");
    }
}
