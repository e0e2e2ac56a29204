//! Loopback endpoints on free ports.

/// A Zenoh TCP endpoint on a loopback port that was free a moment ago
/// (`coop_nodes::ports::free_endpoint`).
pub fn free_endpoint() -> String {
    coop_nodes::ports::free_endpoint().expect("a free loopback port")
}
