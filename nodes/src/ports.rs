//! Loopback ports for the processes of one machine's cell (`sim launch`, the tests).

use std::net::TcpListener;
use std::sync::atomic::{AtomicU32, Ordering};

/// The lowest port the kernel hands to outgoing connections (Linux's
/// `ip_local_port_range`; 32768 when it cannot be read).
fn ephemeral_low() -> u32 {
    std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(32768)
}

/// A Zenoh TCP endpoint on a loopback port that was free a moment ago, below the
/// kernel's ephemeral range: a port inside it (the kernel's own pick for port 0) can
/// be taken, between this check and the process that binds it, by any outgoing
/// connection on the machine (a launch's world once could not listen, `Address
/// already in use`). This process never hands out the same port twice in a row of
/// ten thousand; the kernel's pick when no port below the range is free.
pub fn free_endpoint() -> std::io::Result<String> {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let high = ephemeral_low().clamp(2048, 65536);
    let low = high.saturating_sub(10_000).max(1024);
    let span = high - low;
    // Processes that pick at once (test binaries) start apart.
    let start = std::process::id().wrapping_mul(2_654_435_761) % span;
    for _ in 0..span.min(1000) {
        let k = NEXT.fetch_add(1, Ordering::Relaxed);
        let port = low + (start + k) % span;
        if TcpListener::bind(("127.0.0.1", port as u16)).is_ok() {
            return Ok(format!("tcp/127.0.0.1:{port}"));
        }
    }
    let port = TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    Ok(format!("tcp/127.0.0.1:{port}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_lie_below_the_ephemeral_range_and_differ() {
        let high = ephemeral_low();
        let ports: Vec<u32> = (0..50)
            .map(|_| {
                let e = free_endpoint().unwrap();
                e.rsplit(':').next().unwrap().parse().unwrap()
            })
            .collect();
        assert!(ports.iter().all(|&p| p < high && p >= 1024), "{ports:?}");
        let mut unique = ports.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), ports.len(), "{ports:?}");
    }
}
