//! The simulated metrology camera's protocol over TCP: the greeting, exposures that
//! match the world's true arm positions within the camera's noise, and malformed
//! requests answered with a clear `ERR` line (never a panic, never a dead server).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use focal_plane::metrology::{pose, wire};
use gateway_sim::{Grid, GridConfig, camera};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;

const N: usize = 12;

async fn serving() -> (std::net::SocketAddr, Arc<Mutex<Grid>>) {
    let layout = focal_plane::grid::moons_like().central(N);
    let grid = Arc::new(Mutex::new(
        Grid::new(layout, GridConfig::default()).unwrap(),
    ));
    let listener = camera::bind("127.0.0.1".parse().unwrap(), 0).await.unwrap();
    let address = listener.local_addr().unwrap();
    tokio::spawn(camera::serve(grid.clone(), N, listener, camera::SIGMA_MM));
    (address, grid)
}

struct Client {
    read: BufReader<tokio::net::tcp::OwnedReadHalf>,
    write: tokio::net::tcp::OwnedWriteHalf,
}

impl Client {
    async fn connect(address: std::net::SocketAddr) -> Client {
        let (read, write) = TcpStream::connect(address).await.unwrap().into_split();
        Client {
            read: BufReader::new(read),
            write,
        }
    }

    /// The next line, or `None` once the server closed the connection.
    async fn line(&mut self) -> Option<String> {
        let mut s = String::new();
        let n = tokio::time::timeout(Duration::from_secs(5), self.read.read_line(&mut s))
            .await
            .expect("the camera answers within 5 s")
            .unwrap();
        (n > 0).then_some(s)
    }

    async fn send(&mut self, bytes: &[u8]) {
        self.write.write_all(bytes).await.unwrap();
    }
}

#[tokio::test]
async fn an_exposure_sees_every_fpu_where_the_world_has_it() {
    let (address, grid) = serving().await;
    let mut c = Client::connect(address).await;
    assert_eq!(wire::parse_greeting(&c.line().await.unwrap()), Ok(N));
    c.send(b"MEASURE\n").await;
    assert_eq!(wire::parse_header(&c.line().await.unwrap()), Ok(N));
    let layout = focal_plane::grid::moons_like().central(N);
    let arms = focal_plane::kinematics::Arms::of_layout(&layout);
    let truth: Vec<_> = grid
        .lock()
        .unwrap()
        .nodes
        .iter()
        .map(|n| n.physical.angles())
        .collect();
    for (id, a) in arms.iter().enumerate() {
        let s = wire::parse_sighting(&c.line().await.unwrap(), id)
            .unwrap()
            .expect("seen");
        // The true pose (hidden offsets included), to the camera's noise: the fibre of
        // the pose read back within five times its 12 µm of the true fibre.
        let t = truth[id];
        match pose::resolve(a, &s, Some(pose::Believed::at(t)), 0.5) {
            pose::Solution::Unique(p) => assert!(
                a.fibre(p).distance(a.fibre(t)) < 5.0 * camera::SIGMA_MM,
                "FPU {id}: {p:?}, truly {t:?}"
            ),
            other => panic!("FPU {id}: {other:?}"),
        }
    }
    assert!(wire::is_end(&c.line().await.unwrap()));
}

#[tokio::test]
async fn malformed_requests_get_an_error_line_and_the_server_goes_on() {
    let (address, _grid) = serving().await;
    let mut c = Client::connect(address).await;
    c.line().await.unwrap();
    for (request, named) in [
        (&b"measure\n"[..], "unknown request `measure`"),
        (b"MEASURE ALL\n", "unknown request `MEASURE ALL`"),
        (b"\n", "empty request"),
        (b"\xff\xfe\x00\n", "not UTF-8"),
    ] {
        c.send(request).await;
        let line = c.line().await.unwrap();
        assert!(
            line.starts_with("ERR ") && line.contains(named),
            "{request:?}: {line}"
        );
    }
    // Still serving on the same connection.
    c.send(b"MEASURE\r\n").await;
    assert_eq!(wire::parse_header(&c.line().await.unwrap()), Ok(N));
    for _ in 0..=N {
        c.line().await.unwrap();
    }
    // An endless line: an error, then the connection closes.
    c.send(&[b'A'; 5000]).await;
    let line = c.line().await.unwrap();
    assert!(
        line.starts_with("ERR ") && line.contains("longer than 256"),
        "{line}"
    );
    assert_eq!(c.line().await, None);
    // QUIT closes; the server takes the next client.
    let mut d = Client::connect(address).await;
    d.line().await.unwrap();
    d.send(b"QUIT\n").await;
    assert_eq!(d.line().await, None);
    let mut e = Client::connect(address).await;
    assert_eq!(wire::parse_greeting(&e.line().await.unwrap()), Ok(N));
}

#[test]
fn the_default_port_follows_the_gateways_and_is_bounded() {
    assert_eq!(camera::default_port(4700, 3), Ok(4703));
    assert_eq!(camera::default_port(0, 3), Ok(0));
    let e = camera::default_port(65533, 3).unwrap_err();
    assert!(e.contains("65536") && e.contains("--metrology-port"), "{e}");
}
