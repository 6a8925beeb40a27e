//! The live view in the browser (`--web ADDR` on `fps sim`, `fps observe` and
//! `fps scenario`): the focal plane with every FPU's arms where the simulator has them,
//! coloured by state, the targets, contacts, the controller's tracked intervals and FPS
//! states, bus load per gateway and an event log, at 20 frames a second.
//!
//! The simulator and the controller each expose what the view needs through their own
//! small hooks — the simulator its capture sink and public state behind the grid's lock,
//! the controller its [`controller::control::Watch`] — and only this module, in the
//! harness that wires both, knows them both. The server runs on a thread of its own with
//! its own tokio runtime on the wall clock, so a run in virtual time stays in virtual
//! time; the sampler reads the grid only while a browser is connected.
//!
//! * [`server`] — the page, its script and the WebSocket.
//! * [`hub`] — what browsers are sent and the channel to them; [`log`] the event log.
//! * [`sample`] — one look at the grid; [`look`] the colours; [`frame`] the wire format.
//! * [`tally`] — the buses' traffic; [`fps_app::pace`] the speed control; [`watch`] the
//!   controller's side.

pub mod frame;
pub mod hub;
pub mod log;
pub mod look;
pub mod sample;
pub mod server;
pub mod tally;
pub mod watch;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::body::Bytes;
use focal_plane::Point;
use fps_app::pace::Pace;
use gateway_sim::Grid;
use gateway_sim::capture::{FrameSink, Tee};
use serde_json::json;

use self::hub::{Hub, Msg};
use self::log::Entry;
use self::sample::Attached;

/// Frames per second sent while a browser watches.
pub const FRAME_RATE: u32 = 20;
/// How long the view stays up after a run so the browsers get its end.
const LINGER: Duration = Duration::from_millis(500);

/// A running view.
pub struct Web {
    hub: Arc<Hub>,
    address: SocketAddr,
    stop: Arc<AtomicBool>,
    virtual_time: bool,
}

impl std::fmt::Debug for Web {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Web({})", self.address)
    }
}

/// What the flows (observation, scenario run) show the view.
impl fps_app::view::View for Web {
    fn attach(&self, grid: &Arc<Mutex<Grid>>, title: &str) {
        Web::attach(self, grid, title);
    }

    fn pace(&self) -> Option<&Arc<Pace>> {
        Web::pace(self)
    }

    fn controller_watch(&self) -> Box<dyn controller::control::Watch> {
        Web::controller_watch(self)
    }

    fn set_goals(&self, goals: &[planner::Goal]) {
        Web::set_goals(self, goals);
    }
}

impl Web {
    /// Listens on `address` and starts serving. Runs in virtual time (`virtual_time`) go
    /// at real-time speed until a browser picks another; in real time there is no speed
    /// to pick. The address is bound here, so a port in use is an error before any work
    /// starts.
    pub fn start(address: SocketAddr, virtual_time: bool) -> Result<Web, String> {
        let listener = std::net::TcpListener::bind(address)
            .map_err(|e| format!("--web {address}: cannot listen: {e}"))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| format!("--web {address}: {e}"))?;
        let address = listener
            .local_addr()
            .map_err(|e| format!("--web {address}: {e}"))?;
        let hub = Arc::new(Hub::new(if virtual_time { 1.0 } else { 0.0 }));
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| format!("--web: {e}"))?;
        let router = server::router(hub.clone());
        std::thread::Builder::new()
            .name("fps-web".into())
            .spawn(move || {
                runtime.block_on(async move {
                    match tokio::net::TcpListener::from_std(listener) {
                        Ok(l) => {
                            if let Err(e) = axum::serve(l, router).await {
                                tracing::error!("--web {address}: {e}");
                            }
                        }
                        Err(e) => tracing::error!("--web {address}: {e}"),
                    }
                })
            })
            .map_err(|e| format!("--web: {e}"))?;
        let stop = Arc::new(AtomicBool::new(false));
        let (h, s) = (hub.clone(), stop.clone());
        std::thread::Builder::new()
            .name("fps-web-sampler".into())
            .spawn(move || sampler(&h, &s))
            .map_err(|e| format!("--web: {e}"))?;
        Ok(Web {
            hub,
            address,
            stop,
            virtual_time,
        })
    }

    /// Where to point a browser.
    pub fn url(&self) -> String {
        format!("http://{}/", self.address)
    }

    /// The hub.
    pub fn hub(&self) -> &Arc<Hub> {
        &self.hub
    }

    /// The page's speed control, for a grid served in virtual time.
    pub fn pace(&self) -> Option<&Arc<Pace>> {
        self.virtual_time.then_some(&self.hub.pace)
    }

    /// Blocks until a browser connects, saying where on standard error.
    pub fn wait_for_viewer(&self) {
        if self.hub.viewers() == 0 {
            eprintln!(
                "live view at {} — the run starts when a browser opens it",
                self.url()
            );
        }
        self.hub.wait_for_viewer();
    }

    /// Watches `grid` from now on (its capture sink gains the view's tally; an existing
    /// capture keeps every frame), described to the browsers as `title`.
    pub fn attach(&self, grid: &Arc<Mutex<Grid>>, title: &str) {
        let tally = Arc::new(Mutex::new(tally::Counts::default()));
        let hello = {
            let mut g = grid.lock().expect("grid lock");
            let sink: Box<dyn FrameSink> = Box::new(tally::TallySink(tally.clone()));
            g.capture = Some(match g.capture.take() {
                Some(existing) => Box::new(Tee(vec![existing, sink])),
                None => sink,
            });
            hello(&g, title, self.virtual_time)
        };
        let mut s = self.hub.state.lock().expect("hub lock");
        self.hub.send(Msg::Text(hello.clone()));
        s.hello = Some(hello);
        s.targets = None;
        s.tracked = None;
        s.last_frame = None;
        s.fps = Some(json!({"t": "fps", "line": "", "flags": null}).to_string());
        self.hub.send(Msg::Text(s.fps.clone().unwrap_or_default()));
        s.grid = Some(Attached::new(grid.clone(), tally));
        let entry = Entry {
            t: 0.0,
            kind: "run",
            text: title.to_string(),
            count: 1,
        };
        self.hub.log(&mut s, vec![entry]);
    }

    /// The planned targets (by driver id) for the page, and for "on target". The flows
    /// set them just before planning, so planning begins: the page shows it (the
    /// virtual clock stands still meanwhile) until the controller's next journal line.
    pub fn set_goals(&self, goals: &[planner::Goal]) {
        let targets: Vec<Option<Point>> = goals
            .iter()
            .map(|g| match g {
                planner::Goal::Target { point, .. } => Some(*point),
                _ => None,
            })
            .collect();
        self.set_targets(&targets);
        let n = targets.iter().flatten().count();
        let mut s = self.hub.state.lock().expect("hub lock");
        let entry = Entry {
            t: now_s(&s),
            kind: "plan",
            text: format!(
                "{PLANNING}: the move of {n} FPUs with targets{}",
                if self.virtual_time {
                    " (the virtual clock stands still meanwhile)"
                } else {
                    ""
                }
            ),
            count: 1,
        };
        self.hub.begin_phase(&mut s, PLANNING, entry);
    }

    /// The FPUs' targets (by driver id) for the page, and for "on target".
    pub fn set_targets(&self, targets: &[Option<Point>]) {
        let mut s = self.hub.state.lock().expect("hub lock");
        let list: Vec<_> = targets
            .iter()
            .enumerate()
            .filter_map(|(i, t)| t.map(|p| json!([i, round(p.x), round(p.y)])))
            .collect();
        let text = json!({"t": "targets", "p": list}).to_string();
        self.hub.send(Msg::Text(text.clone()));
        s.targets = Some(text);
        if let Some(a) = s.grid.as_mut() {
            a.targets = targets.to_vec();
            a.targets.resize(a.arms.len(), None);
        }
    }

    /// The controller's hook into the view.
    pub fn controller_watch(&self) -> Box<dyn controller::control::Watch> {
        Box::new(watch::ControllerView(self.hub.clone()))
    }

    /// A line for the event log (e.g. a scenario's verdict).
    pub fn note(&self, kind: &'static str, text: String) {
        let mut s = self.hub.state.lock().expect("hub lock");
        let t = now_s(&s);
        let entry = Entry {
            t,
            kind,
            text,
            count: 1,
        };
        self.hub.log(&mut s, vec![entry]);
    }

    /// The run is over: a last frame, the end message, and a moment for the browsers to
    /// receive them.
    pub fn finish(&self, text: &str) {
        if let Some(m) = take_frame(&self.hub) {
            self.hub.send(m);
        }
        {
            let mut s = self.hub.state.lock().expect("hub lock");
            let t = now_s(&s);
            self.hub.end_phase(&mut s, t);
            let entry = Entry {
                t,
                kind: "run",
                text: format!("run over: {text}"),
                count: 1,
            };
            self.hub.log(&mut s, vec![entry]);
        }
        self.hub
            .send(Msg::Text(json!({"t": "end", "text": text}).to_string()));
        self.stop.store(true, Ordering::SeqCst);
        if self.hub.viewers() > 0 {
            std::thread::sleep(LINGER);
        }
    }
}

/// What the page and the log call planning (the CLI's spinner says the same).
const PLANNING: &str = "planning and verification";

/// The attached grid's virtual seconds (0 before one is attached).
fn now_s(s: &hub::State) -> f64 {
    s.grid
        .as_ref()
        .map_or(0.0, |a| a.grid.lock().expect("grid lock").now as f64 / 1e7)
}

fn round(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

/// The layout message: every FPU's layout id and centre, the arm lengths, the gateways.
fn hello(g: &Grid, title: &str, virtual_time: bool) -> String {
    let fpus: Vec<_> = g
        .layout
        .units
        .iter()
        .map(|u| json!([u.id, round(u.centre.x), round(u.centre.y)]))
        .collect();
    let p = &g.layout.params;
    json!({
        "t": "hello",
        "title": title,
        "source": g.layout.source,
        "virtual": virtual_time,
        "gateways": g.gateways.len(),
        "alpha_mm": p.length1,
        "beta_mm": p.length2,
        "fpus": fpus,
    })
    .to_string()
}

/// A frame of the attached grid, its log entries logged (`None`: nothing attached).
fn take_frame(hub: &Hub) -> Option<Msg> {
    let mut s = hub.state.lock().expect("hub lock");
    let (frame, log) = s.grid.as_mut()?.sample();
    hub.log(&mut s, log);
    let bytes = Bytes::from(frame.encode());
    s.last_frame = Some(bytes.clone());
    Some(Msg::Binary(bytes))
}

/// Samples the attached grid at [`FRAME_RATE`] while anyone watches.
fn sampler(hub: &Hub, stop: &AtomicBool) {
    let period = Duration::from_secs(1) / FRAME_RATE;
    let mut next = Instant::now();
    while !stop.load(Ordering::SeqCst) {
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
        if hub.viewers() == 0 {
            continue;
        }
        if let Some(m) = take_frame(hub) {
            hub.send(m);
        }
    }
}
