//! Loopback endpoints on free ports.

/// A Zenoh TCP endpoint on a loopback port that was free a moment ago.
pub fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free loopback port")
        .port();
    format!("tcp/127.0.0.1:{port}")
}
