//! What the cluster tests share.
#![allow(dead_code)] // each test file uses its own part

use std::time::Duration;
use urbanhuro_distributed::ClusterConfig;

/// A free TCP port on loopback (bound and released, so a test's process can listen on it).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The configurations of the processes of a two-process cluster on free loopback ports, two
/// workers each (index them by process).
pub fn two_processes() -> [ClusterConfig; 2] {
    let addresses = vec![
        format!("127.0.0.1:{}", free_port()),
        format!("127.0.0.1:{}", free_port()),
    ];
    [0, 1].map(|process| ClusterConfig {
        workers: 2,
        processes: 2,
        process,
        addresses: addresses.clone(),
        timeout: Duration::from_secs(20),
    })
}
