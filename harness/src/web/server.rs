//! The HTTP side: the page and its script (built into the binary), and `/ws`, the
//! WebSocket every browser gets its frames on and sends its speed choice back through.

use std::sync::Arc;

use axum::Router;
use axum::extract::State;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use serde_json::json;
use tokio::sync::broadcast::error::RecvError;

use super::hub::{Hub, Msg};

/// The page.
const PAGE: &str = include_str!("page.html");
/// Its script.
const SCRIPT: &str = include_str!("view.js");

/// The routes.
pub fn router(hub: Arc<Hub>) -> Router {
    Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route("/view.js", get(script))
        .route("/ws", get(socket))
        .with_state(hub)
}

async fn script() -> Response {
    (
        [(
            axum::http::header::CONTENT_TYPE,
            "text/javascript; charset=utf-8",
        )],
        SCRIPT,
    )
        .into_response()
}

async fn socket(ws: WebSocketUpgrade, State(hub): State<Arc<Hub>>) -> Response {
    ws.on_upgrade(move |s| viewer(s, hub))
}

fn message(m: Msg) -> Message {
    match m {
        Msg::Text(t) => Message::Text(t.into()),
        Msg::Binary(b) => Message::Binary(b),
    }
}

/// One browser: the greeting, then every broadcast message; speed choices back.
async fn viewer(mut socket: WebSocket, hub: Arc<Hub>) {
    // Subscribe before the greeting so nothing falls between the two.
    let mut rx = hub.tx.subscribe();
    for m in hub.greeting() {
        if socket.send(message(m)).await.is_err() {
            return;
        }
    }
    hub.viewer_joined();
    loop {
        tokio::select! {
            m = rx.recv() => match m {
                Ok(m) => {
                    if socket.send(message(m)).await.is_err() {
                        break;
                    }
                }
                // A slow browser skips frames rather than hold anyone up.
                Err(RecvError::Lagged(_)) => continue,
                Err(RecvError::Closed) => break,
            },
            m = socket.recv() => match m {
                Some(Ok(Message::Text(t))) => speed(&hub, t.as_str()),
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                Some(Ok(_)) => {}
            },
        }
    }
    hub.viewer_left();
}

/// A browser's `{"speed": X}`: the new pace for everyone, echoed to every browser.
fn speed(hub: &Hub, text: &str) {
    let Some(x) = serde_json::from_str::<serde_json::Value>(text)
        .ok()
        .and_then(|v| v.get("speed").and_then(|s| s.as_f64()))
    else {
        return;
    };
    if hub.pace.set_speed(x).is_ok() {
        hub.send(Msg::Text(json!({"t": "speed", "x": x}).to_string()));
    }
}
