//! franka-sim's FR3 server (`scripts/franka_sim_server.py`) on a free loopback port,
//! stopped with SIGTERM when dropped.

use std::net::TcpListener;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// franka-sim's Python (see [`crate::python::franka_sim`]), or `None` after logging
/// `test`'s skip of `what` in the gate log, as CI's summary lists it.
pub fn python_or_skip(test: &str, what: &str) -> Option<std::path::PathBuf> {
    let python = crate::python::franka_sim();
    if python.is_none() {
        crate::gate::skip(
            test,
            what,
            "no franka-sim Python (run scripts/franka-sim-test.sh)",
        );
    }
    python
}

/// A running franka-sim server.
pub struct FrankaSim {
    child: Child,
    port: u16,
}

impl FrankaSim {
    /// Starts one with `python` (see [`crate::python::franka_sim`]); `extra` goes to
    /// the script (e.g. `--lenient`). Waits until it listens (at most 60 s).
    pub fn start(python: &std::path::Path, extra: &[&str]) -> FrankaSim {
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free loopback port")
            .port();
        let script = crate::paths::root().join("scripts/franka_sim_server.py");
        let child = Command::new(python)
            .arg(script)
            .args(["--host", "127.0.0.1", "--port", &port.to_string()])
            .args(extra)
            .stdin(Stdio::null())
            .spawn()
            .expect("starting scripts/franka_sim_server.py");
        let mut sim = FrankaSim { child, port };
        let until = Instant::now() + Duration::from_secs(60);
        while !listening(port) {
            if let Ok(Some(status)) = sim.child.try_wait() {
                panic!("franka-sim exited before listening: {status}");
            }
            assert!(
                Instant::now() < until,
                "franka-sim did not listen within 60 s"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        sim
    }

    /// `127.0.0.1:<port>`, as the FR3 driver takes it.
    pub fn address(&self) -> String {
        format!("127.0.0.1:{}", self.port)
    }
}

/// Whether a socket listens on 127.0.0.1:`port` (from /proc/net/tcp: a probe
/// connection would count as a client that came and went).
fn listening(port: u16) -> bool {
    let want = format!("0100007F:{port:04X}");
    std::fs::read_to_string("/proc/net/tcp").is_ok_and(|t| {
        t.lines().any(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            f.len() > 3 && f[1] == want && f[3] == "0A"
        })
    })
}

impl Drop for FrankaSim {
    fn drop(&mut self) {
        // SIGTERM (the server ignores SIGINT), then at most 10 s before SIGKILL.
        unsafe {
            libc::kill(self.child.id() as i32, libc::SIGTERM);
        }
        let until = Instant::now() + Duration::from_secs(10);
        while Instant::now() < until {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        drop(self.child.kill());
        drop(self.child.wait());
    }
}
