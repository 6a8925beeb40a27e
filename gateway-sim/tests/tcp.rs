//! Real-time mode over real TCP connections.

use std::time::Duration;

use focal_plane::grid;
use focal_plane::kinematics::{self, ArmAngles};
use fpu_firmware::ethercan::{self, Decoder};
use fpu_firmware::{FirmwareConfig, FirmwareVersion};
use gateway_sim::{Grid, GridConfig, server};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

fn stuff(raw: &[u8]) -> Vec<u8> {
    let mut out = heapless::Vec::new();
    ethercan::encode(raw, &mut out).unwrap();
    out.to_vec()
}

/// Reads raw messages until `n` have arrived (or 5 s pass).
async fn read_messages(stream: &mut TcpStream, decoder: &mut Decoder, n: usize) -> Vec<Vec<u8>> {
    let mut got = Vec::new();
    let mut buf = [0u8; 1024];
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    while got.len() < n {
        let read = tokio::time::timeout_at(deadline, stream.read(&mut buf)).await;
        let Ok(Ok(k)) = read else { break };
        if k == 0 {
            break;
        }
        got.extend(
            buf[..k]
                .iter()
                .filter_map(|&b| decoder.push(b))
                .map(|m| m.to_vec()),
        );
    }
    got
}

#[tokio::test]
async fn appendix_a_over_tcp_and_one_client_per_gateway() {
    let config = GridConfig {
        firmware: FirmwareConfig {
            version: FirmwareVersion::REFERENCE_SIMULATOR,
            ..FirmwareConfig::default()
        },
        start: ArmAngles {
            alpha: kinematics::alpha_deg(-6),
            beta: kinematics::beta_deg(-1),
        },
        ..GridConfig::default()
    };
    let grid = Grid::new(grid::moons_like().central(1), config).unwrap();
    let listeners = server::bind(&grid, "127.0.0.1".parse().unwrap(), 0)
        .await
        .unwrap();
    let addr = listeners[0].local_addr().unwrap();
    let (stop, stop_rx) = tokio::sync::oneshot::channel();
    let server = tokio::spawn(server::serve(grid, listeners, stop_rx));

    let mut client = TcpStream::connect(addr).await.unwrap();
    client.set_nodelay(true).unwrap();
    let mut decoder = Decoder::new();
    // A second client is refused: its connection is closed straight away.
    let mut second = TcpStream::connect(addr).await.unwrap();
    let mut b = [0u8; 8];
    let closed = tokio::time::timeout(Duration::from_secs(2), second.read(&mut b)).await;
    assert!(
        matches!(closed, Ok(Ok(0)) | Ok(Err(_))),
        "second client not refused: {closed:?}"
    );

    let script: [(&str, &[&str]); 5] = [
        ("06 77 07 01", &[]),
        ("00 01 03 01 07", &["00 01 01 01 07 00 01 00 00 00 00"]),
        ("00 01 03 02 10", &["00 01 01 02 10 00 02 00 00 92 08"]),
        ("00 01 03 03 17", &["00 01 01 03 17 53 30 30 30 30 30"]),
        (
            "00 81 01 05 09 00",
            &[
                "00 01 01 05 09 00 03 00 00 00 00",
                "00 01 01 05 1A 10 04 06 00 01 00",
            ],
        ),
    ];
    for (req, want) in script {
        client.write_all(&stuff(&hex(req))).await.unwrap();
        let got = read_messages(&mut client, &mut decoder, want.len()).await;
        let want: Vec<Vec<u8>> = want.iter().map(|w| hex(w)).collect();
        assert_eq!(got, want, "after {req}");
    }
    stop.send(()).unwrap();
    let grid = server.await.unwrap();
    assert_eq!(grid.gateways[0].decoder_stats().discarded, 0);
}

#[tokio::test]
async fn a_tcp_disconnect_fault_closes_the_client_connection_and_a_new_one_is_served() {
    use gateway_sim::{Fault, Trigger};
    let mut grid = Grid::new(grid::moons_like().central(2), GridConfig::default()).unwrap();
    grid.schedule_fault(
        Trigger::At(100 * 10_000),
        Fault::TcpDisconnect { gateway: 0 },
    );
    let listeners = server::bind(&grid, "127.0.0.1".parse().unwrap(), 0)
        .await
        .unwrap();
    let addr = listeners[0].local_addr().unwrap();
    let (stop, stop_rx) = tokio::sync::oneshot::channel();
    let server = tokio::spawn(server::serve(grid, listeners, stop_rx));
    let mut client = TcpStream::connect(addr).await.unwrap();
    let mut b = [0u8; 16];
    let eof = tokio::time::timeout(Duration::from_secs(3), client.read(&mut b)).await;
    assert!(
        matches!(eof, Ok(Ok(0))),
        "connection not closed by the fault: {eof:?}"
    );
    drop(client);
    tokio::time::sleep(Duration::from_millis(50)).await;
    // The gateway takes a new client and answers it.
    let mut again = TcpStream::connect(addr).await.unwrap();
    again
        .write_all(&stuff(&hex("00 01 03 01 07")))
        .await
        .unwrap();
    let got = read_messages(&mut again, &mut Decoder::new(), 1).await;
    assert_eq!(got.len(), 1);
    stop.send(()).unwrap();
    server.await.unwrap();
}

/// Issue 16, fix 1: the real grid driver connects to 127.0.0.1:4700–4702 and sends the
/// SYNC configuration to every gateway before anything else, whatever the number of FPUs.
/// A 10-FPU grid (all on gateway 0) must still serve three gateways, the two beyond its
/// FPUs behaving as gateways with empty buses.
#[tokio::test]
async fn a_ten_fpu_grid_serves_three_gateways_like_the_real_driver_connects() {
    let grid = Grid::new(grid::moons_like().central(10), GridConfig::default()).unwrap();
    let listeners = server::bind(&grid, "127.0.0.1".parse().unwrap(), 0)
        .await
        .unwrap();
    assert_eq!(listeners.len(), 3, "one listener per configured gateway");
    let addrs: Vec<_> = listeners.iter().map(|l| l.local_addr().unwrap()).collect();
    let (stop, stop_rx) = tokio::sync::oneshot::channel();
    let server = tokio::spawn(server::serve(grid, listeners, stop_rx));

    // The driver's connect(): all three sockets first, then the SYNC configuration (with
    // the DELY frames it prepends) to each gateway in turn.
    let mut clients = Vec::new();
    for a in &addrs {
        let c = TcpStream::connect(a).await.unwrap();
        c.set_nodelay(true).unwrap();
        clients.push((c, Decoder::new()));
    }
    for (c, _) in clients.iter_mut() {
        for raw in ["06 77 07 01", "08 00 00 01 03", "0A 00 00 1F"] {
            c.write_all(&stuff(&hex(raw))).await.unwrap();
        }
    }
    for (c, _) in clients.iter_mut() {
        for raw in ["09 00 00 01 02", "0B 00 00 1F"] {
            c.write_all(&stuff(&hex(raw))).await.unwrap();
        }
    }
    // Rows: gateway, request, the replies it must produce (none: an absent FPU).
    let rows: [(usize, &str, &[&str]); 5] = [
        (0, "00 01 03 01 07", &["00 01 01 01 07 00 01 00 00 00 00"]),
        (1, "C0 00 00", &["C0 00 00 01 01"]),
        (2, "C0 00 00", &["C0 00 00 01 01"]),
        (1, "00 01 03 02 07", &[]),
        (2, "03 05 03 03 07", &[]),
    ];
    for (g, req, want) in rows {
        let (c, dec) = &mut clients[g];
        c.write_all(&stuff(&hex(req))).await.unwrap();
        let got = if want.is_empty() {
            // Nothing may come back within a generous wait.
            let mut buf = [0u8; 64];
            match tokio::time::timeout(Duration::from_millis(300), c.read(&mut buf)).await {
                Err(_) => Vec::new(),
                Ok(Ok(0)) => panic!("gateway {g} closed the connection"),
                Ok(r) => vec![format!("{r:?}").into_bytes()],
            }
        } else {
            read_messages(c, dec, want.len()).await
        };
        let want: Vec<Vec<u8>> = want.iter().map(|w| hex(w)).collect();
        assert_eq!(got, want, "gateway {g} after {req}");
    }
    stop.send(()).unwrap();
    let grid = server.await.unwrap();
    for g in 0..3 {
        assert!(grid.gateways[g].sync[0].is_some() && grid.gateways[g].sync[1].is_some());
        assert_eq!(grid.gateways[g].masks, [0x1F, 0x1F], "gateway {g}");
        assert_eq!(grid.gateways[g].stats.refused, 0, "gateway {g}");
    }
}
