//! The live view's server (issue 15, part 2) through the `fps` binary: the WebSocket
//! streams frames of every FPU of the grid (and the injected collision in them), `fps sim
//! --web` shows a simulator that clients drive, and a bad or busy `--web` address stops
//! the command before any work with the address named. The page itself is tested in a
//! real browser by `.ci/browser-test.sh`.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Stdio};
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use tokio_tungstenite::tungstenite::Message;

mod common;

use common::{fps, refused};

fn full_grid_scenario() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/web/full-grid-collision.toml")
}

/// A child `fps` with a view, killed on drop; `ws` is the address of its WebSocket.
struct Viewed {
    child: Child,
    ws: String,
}

impl Viewed {
    /// Starts `fps ARGS` and waits for the "live view at http://…" line on standard error
    /// (`stderr`) or standard output.
    fn start(args: &[&str], on_stderr: bool) -> Viewed {
        let mut cmd = fps();
        cmd.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
        let mut child = cmd.spawn().unwrap();
        let (watched, other): (Box<dyn std::io::Read + Send>, Box<dyn std::io::Read + Send>) =
            if on_stderr {
                (
                    Box::new(child.stderr.take().unwrap()),
                    Box::new(child.stdout.take().unwrap()),
                )
            } else {
                (
                    Box::new(child.stdout.take().unwrap()),
                    Box::new(child.stderr.take().unwrap()),
                )
            };
        std::thread::spawn(move || BufReader::new(other).lines().for_each(drop));
        let mut lines = BufReader::new(watched).lines();
        let mut url = None;
        for line in lines.by_ref() {
            let line = line.unwrap();
            if let Some(rest) = line.split("live view at http://").nth(1) {
                url = rest.split_whitespace().next().map(str::to_string);
                break;
            }
        }
        std::thread::spawn(move || lines.for_each(drop));
        let host = url.expect("fps prints where its view is");
        Viewed {
            child,
            ws: format!("ws://{}ws", host),
        }
    }
}

impl Drop for Viewed {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A frame's FPU count, its touching pairs and its looks.
fn frame(b: &[u8]) -> Option<(usize, Vec<u8>)> {
    if b.first() != Some(&1) {
        return None;
    }
    let gateways = usize::from(b[1]);
    let n = usize::from(u16::from_le_bytes([b[2], b[3]]));
    let at = 16 + 2 * gateways;
    let pairs = usize::from(u16::from_le_bytes([b[at], b[at + 1]]));
    let fpus = at + 2 + 4 * pairs;
    assert_eq!(
        b.len(),
        fpus + 9 * n,
        "a frame is 9 bytes an FPU after its header"
    );
    Some((n, (0..n).map(|i| b[fpus + 9 * i + 8]).collect()))
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

#[test]
fn the_socket_streams_every_fpu_and_the_collision_of_a_scenario() {
    let scenario = full_grid_scenario();
    let view = Viewed::start(
        &[
            "scenario",
            scenario.to_str().unwrap(),
            "--web",
            "127.0.0.1:0",
        ],
        true,
    );
    runtime().block_on(async {
        let (mut ws, _) = tokio_tungstenite::connect_async(&view.ws).await.unwrap();
        ws.send(Message::text(r#"{"speed": 0}"#)).await.unwrap();
        let (mut hello, mut frames, mut most_red, mut ended) = (None, 0, 0, None);
        let (mut log, mut fps_lines) = (Vec::new(), Vec::<String>::new());
        let deadline = tokio::time::Instant::now() + Duration::from_secs(300);
        while ended.is_none() {
            let m = tokio::time::timeout_at(deadline, ws.next())
                .await
                .expect("the run ends within 300 s")
                .expect("the socket stays open until the end")
                .unwrap();
            match m {
                Message::Text(t) => {
                    let v: serde_json::Value = serde_json::from_str(&t).unwrap();
                    match v["t"].as_str() {
                        Some("hello") => hello = Some(v["fpus"].as_array().unwrap().len()),
                        Some("log") => log.extend(
                            v["e"]
                                .as_array()
                                .unwrap()
                                .iter()
                                .map(|e| e[2].as_str().unwrap().to_string()),
                        ),
                        Some("end") => ended = Some(v["text"].as_str().unwrap().to_string()),
                        Some("fps") => fps_lines.push(v["line"].as_str().unwrap().to_string()),
                        _ => {}
                    }
                }
                Message::Binary(b) => {
                    if let Some((n, looks)) = frame(&b) {
                        assert_eq!(n, 1062);
                        frames += 1;
                        let red = looks.iter().filter(|&&l| l == 4).count();
                        most_red = most_red.max(red);
                    }
                }
                _ => {}
            }
        }
        assert_eq!(hello, Some(1062), "the layout message lists every FPU");
        assert!(frames >= 5, "{frames} frames");
        assert_eq!(most_red, 2, "the forced contact turns exactly two FPUs red");
        assert!(
            log.iter().any(|l| l.starts_with("contact FPU 1 – FPU 2")),
            "{log:?}"
        );
        assert!(
            log.iter()
                .any(|l| l.contains("FINISHED_MOTION error Collision")),
            "{log:?}"
        );
        assert_eq!(ended.as_deref(), Some("1 of 1 scenarios passed"));
        // The controller's FPS states, as it reports them after each journal line.
        let before = fps_lines
            .iter()
            .position(|l| l.starts_with("NOT INITIALISED"));
        let after = fps_lines
            .iter()
            .rposition(|l| l.starts_with("INITIALISED, KNOWN, SAFE"));
        assert!(
            matches!((before, after), (Some(b), Some(a)) if b < a),
            "{fps_lines:?}"
        );
    });
}

#[test]
fn fps_sim_shows_the_grid_its_clients_drive() {
    let view = Viewed::start(
        &[
            "sim",
            "--fpus",
            "10",
            "--port",
            "0",
            "--log-level",
            "warn",
            "--web",
            "127.0.0.1:0",
        ],
        false,
    );
    runtime().block_on(async {
        let (mut ws, _) = tokio_tungstenite::connect_async(&view.ws).await.unwrap();
        let mut hello = None;
        loop {
            let m = tokio::time::timeout(Duration::from_secs(30), ws.next())
                .await
                .expect("a frame within 30 s")
                .unwrap()
                .unwrap();
            match m {
                Message::Text(t) if t.contains(r#""t":"hello""#) => {
                    let v: serde_json::Value = serde_json::from_str(&t).unwrap();
                    assert_eq!(v["virtual"], false, "no speed control in real time");
                    hello = Some(v["fpus"].as_array().unwrap().len());
                }
                Message::Binary(b) => {
                    if let Some((n, looks)) = frame(&b) {
                        assert_eq!(n, 10);
                        // At power-on every FPU is at its datum.
                        assert!(looks.iter().all(|&l| l == 2), "{looks:?}");
                        break;
                    }
                }
                _ => {}
            }
        }
        assert_eq!(hello, Some(10));
    });
}

#[test]
fn a_bad_web_address_stops_the_command_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    for bad in ["nowhere", "70000", "localhost:http"] {
        refused(
            fps()
                .args(["observe", "--web", bad, "--report"])
                .arg(&report),
            30,
            &["--web", bad],
        );
    }
    assert!(!report.exists(), "nothing was written");
    refused(
        fps().args([
            "observe",
            "--web",
            "127.0.0.1:8080",
            "--gateways",
            "127.0.0.1:4700,127.0.0.1:4701,127.0.0.1:4702",
        ]),
        30,
        &["--web", "fps sim --web"],
    );
}

#[test]
fn a_port_in_use_is_named() {
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = busy.local_addr().unwrap().to_string();
    let scenario = full_grid_scenario();
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let cases: Vec<Vec<std::ffi::OsString>> = vec![
        vec![
            "scenario".into(),
            scenario.clone().into(),
            "--web".into(),
            address.clone().into(),
        ],
        vec![
            "observe".into(),
            "--web".into(),
            address.clone().into(),
            "--report".into(),
            report.clone().into(),
        ],
        vec![
            "sim".into(),
            "--port".into(),
            "0".into(),
            "--web".into(),
            address.clone().into(),
        ],
    ];
    for args in cases {
        let err = refused(fps().args(&args), 30, &["--web", &address, "in use"]);
        assert!(!err.contains("listening"), "{err}");
    }
    assert!(!report.exists(), "observe wrote nothing");
}
