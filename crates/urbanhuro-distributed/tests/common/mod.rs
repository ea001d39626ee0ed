//! What the cluster tests share.

/// A free TCP port on loopback (bound and released, so a test's process can listen on it).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}
