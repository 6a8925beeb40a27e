//! The HTTP side: the page, its script and its icon (built into the binary), and `/ws`,
//! the WebSocket every browser gets its frames on and sends its speed choice back
//! through.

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
/// Its icon (the page links it; `/favicon.ico` too, for a browser that asks anyway): a
/// patrol circle and an FPU's two arms.
pub const ICON: &str = r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 32 32"><rect width="32" height="32" rx="6" fill="#10151c"/><circle cx="16" cy="16" r="12" fill="none" stroke="#4dabf7" stroke-width="2"/><path d="M16 16 L22 10 L13 6" fill="none" stroke="#51cf66" stroke-width="3" stroke-linecap="round" stroke-linejoin="round"/><circle cx="13" cy="6" r="2.5" fill="#ffd43b"/></svg>"##;

/// The routes.
pub fn router(hub: Arc<Hub>) -> Router {
    Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route("/view.js", get(script))
        .route("/favicon.svg", get(icon))
        .route("/favicon.ico", get(icon))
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

async fn icon() -> Response {
    (
        [
            (axum::http::header::CONTENT_TYPE, "image/svg+xml"),
            (axum::http::header::CACHE_CONTROL, "max-age=86400"),
        ],
        ICON,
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
