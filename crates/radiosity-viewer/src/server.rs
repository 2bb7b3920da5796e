//! The HTTP and WebSocket server: embedded assets, the access token (required when listening
//! beyond loopback), Host and Origin checks, and one WebSocket per page.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use axum::Router;
use axum::body::{Body, Bytes};
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{FromRequestParts, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use futures_util::{SinkExt, StreamExt};
use radiosity::{ImageSettings, RenderMode};
use serde_json::json;
use tokio::sync::{broadcast, mpsc};

use crate::assets;
use crate::protocol::{self, Command, MAX_MESSAGE_BYTES};
use crate::worker::{Hub, Out, Restart, lock};

/// What the handlers share.
#[derive(Clone)]
pub struct App {
    pub hub: Arc<Hub>,
    /// Required in the URL (`?token=`) or the cookie it sets; `None` on loopback.
    pub token: Option<String>,
    /// Loopback only: the Host header must name the loopback (against DNS rebinding).
    pub loopback: bool,
    rendering: Arc<AtomicBool>,
}

const COOKIE: &str = "radiosity_token";

impl App {
    pub fn new(hub: Arc<Hub>, token: Option<String>, loopback: bool) -> Self {
        App {
            hub,
            token,
            loopback,
            rendering: Arc::new(AtomicBool::new(false)),
        }
    }
}

pub fn router(app: App) -> Router {
    Router::new()
        .route("/ws", get(ws))
        .fallback(asset)
        .layer(axum::middleware::from_fn_with_state(app.clone(), guard))
        .with_state(app)
}

/// Refuses (403) requests without the token and, on loopback, with a foreign Host.
async fn guard(State(app): State<App>, req: Request, next: axum::middleware::Next) -> Response {
    if app.loopback && !host_is_loopback(req.headers()) {
        return (StatusCode::FORBIDDEN, "forbidden: Host is not the loopback").into_response();
    }
    let mut set_cookie = false;
    if let Some(token) = &app.token {
        let from_query = req
            .uri()
            .query()
            .unwrap_or("")
            .split('&')
            .filter_map(|kv| kv.strip_prefix("token="))
            .any(|t| same(t, token));
        let from_cookie = req
            .headers()
            .get_all(header::COOKIE)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(';'))
            .filter_map(|kv| kv.trim().strip_prefix(COOKIE)?.strip_prefix('='))
            .any(|t| same(t, token));
        if !(from_query || from_cookie) {
            return (StatusCode::FORBIDDEN, "forbidden: the access token is missing or wrong").into_response();
        }
        set_cookie = from_query;
    }
    let mut response = next.run(req).await;
    if let (true, Some(token)) = (set_cookie, &app.token)
        && let Ok(v) = HeaderValue::from_str(&format!("{COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict"))
    {
        response.headers_mut().insert(header::SET_COOKIE, v);
    }
    response
}

/// Compares in time independent of where the strings differ.
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

fn host_is_loopback(headers: &HeaderMap) -> bool {
    let Some(host) = headers.get(header::HOST).and_then(|h| h.to_str().ok()) else {
        return false;
    };
    let name = match host.strip_prefix('[') {
        Some(rest) => rest.split(']').next().unwrap_or(""),
        None => host.rsplit_once(':').map_or(host, |(n, _)| n),
    };
    matches!(name, "127.0.0.1" | "localhost" | "::1")
}

/// An embedded asset, by exact path; 404 for anything else (no path reaches the file system).
async fn asset(req: Request) -> Response {
    match assets::get(req.uri().path()) {
        Some((kind, bytes)) => (
            [(header::CONTENT_TYPE, kind), (header::CACHE_CONTROL, "no-cache")],
            Body::from(Bytes::from_static(bytes)),
        )
            .into_response(),
        None => (StatusCode::NOT_FOUND, "not found").into_response(),
    }
}

/// The WebSocket upgrade, refused (403) when the Origin is another site's.
async fn ws(State(app): State<App>, req: Request) -> Response {
    let (mut parts, _) = req.into_parts();
    let headers = parts.headers.clone();
    if let Some(origin) = headers.get(header::ORIGIN).and_then(|o| o.to_str().ok()) {
        let host = headers.get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
        let authority = origin.split_once("://").map_or("", |(_, a)| a);
        if authority != host {
            return (StatusCode::FORBIDDEN, "forbidden: cross-origin WebSocket").into_response();
        }
    }
    let upgrade = match WebSocketUpgrade::from_request_parts(&mut parts, &()).await {
        Ok(u) => u,
        Err(e) => return e.into_response(),
    };
    upgrade
        .max_message_size(MAX_MESSAGE_BYTES)
        .max_frame_size(MAX_MESSAGE_BYTES)
        .on_upgrade(move |socket| page(socket, app))
}

fn text(value: serde_json::Value) -> Message {
    Message::Text(value.to_string().into())
}

fn error_frame(text: &str) -> Message {
    self::text(json!({"type": "error", "text": text}))
}

/// One page's connection: the current state first, then every update, and its commands.
async fn page(socket: WebSocket, app: App) {
    let (mut sink, mut stream) = socket.split();
    let mut rx = app.hub.tx.subscribe();
    let (first, update_sent): (Vec<Message>, bool) = {
        let l = lock(&app.hub.latest);
        let mut v = vec![Message::Text(l.hello.clone().into())];
        v.extend(l.mesh.clone().map(Message::Binary));
        v.extend(l.update.clone().map(Message::Binary));
        v.extend(l.progress.clone().map(|p| Message::Text(p.into())));
        v.extend(l.groups.iter().cloned().map(Message::Binary));
        (v, l.update.is_some())
    };
    let (reply, mut replies) = mpsc::channel::<Message>(16);
    let (ack, mut acks) = mpsc::channel::<()>(4);
    let hub = app.hub.clone();
    let writer = tokio::spawn(async move {
        for m in first {
            if sink.send(m).await.is_err() {
                return;
            }
        }
        // One update frame in flight: the next is sent when the page acknowledges it, and only
        // the latest waits meanwhile.
        let (mut in_flight, mut waiting): (bool, Option<Bytes>) = (update_sent, None);
        loop {
            let m = tokio::select! {
                r = rx.recv() => match r {
                    Ok(Out::Text(t)) => Message::Text(t.into()),
                    Ok(Out::Binary(b)) if b.starts_with(b"RAD0") && in_flight => {
                        waiting = Some(b);
                        continue;
                    }
                    Ok(Out::Binary(b)) => {
                        in_flight |= b.starts_with(b"RAD0");
                        Message::Binary(b)
                    }
                    // A slow page skips to the latest update.
                    Err(broadcast::error::RecvError::Lagged(_)) => {
                        waiting = lock(&hub.latest).update.clone();
                        continue;
                    }
                    Err(broadcast::error::RecvError::Closed) => return,
                },
                r = acks.recv() => match (r, waiting.take()) {
                    (None, _) => return,
                    (Some(()), Some(b)) => Message::Binary(b),
                    (Some(()), None) => {
                        in_flight = false;
                        continue;
                    }
                },
                r = replies.recv() => match r { Some(m) => m, None => return },
            };
            if sink.send(m).await.is_err() {
                return;
            }
        }
    });
    while let Some(Ok(message)) = stream.next().await {
        match message {
            Message::Text(t) => match protocol::parse_command(t.as_str()) {
                Ok(Command::Ack {}) => {
                    let _ = ack.try_send(());
                }
                Ok(cmd) => handle(cmd, &app, &reply).await,
                Err(e) => {
                    let _ = reply.send(error_frame(&e)).await;
                }
            },
            Message::Binary(_) => {
                let _ = reply.send(error_frame("binary messages are not accepted")).await;
            }
            Message::Close(_) => break,
            _ => {}
        }
    }
    writer.abort();
}

async fn handle(cmd: Command, app: &App, reply: &mpsc::Sender<Message>) {
    let hub = &app.hub;
    match cmd {
        Command::Ack {} => {}
        Command::Pause {} => hub.control(|c| c.paused = true),
        Command::Resume {} => hub.control(|c| c.paused = false),
        Command::Step {} => hub.control(|c| {
            c.paused = true;
            c.steps += 1
        }),
        Command::Pace { shots_per_second } => match shots_per_second {
            Some(p) if !(p.is_finite() && p > 0.0 && p <= 10_000.0) => {
                let _ = reply.send(error_frame("shots_per_second must be in (0, 10000]")).await;
            }
            p => hub.control(|c| c.pace = p),
        },
        Command::Restart {
            solver,
            meshing,
            element_size,
        } => hub.restart(Restart {
            solver,
            meshing,
            element_size,
        }),
        Command::Reflectance { material, reflectance } => {
            // The session checks the values as a scene file's; the name only selects.
            if material.len() > 256 {
                return drop(reply.send(error_frame("material name too long")).await);
            }
            hub.control(|c| c.edits.push((material, reflectance)));
        }
        Command::Element { id } => {
            let hub = hub.clone();
            let m = tokio::task::spawn_blocking(move || element(&hub, id as usize)).await;
            let _ = reply
                .send(m.unwrap_or_else(|_| error_frame("element query failed")))
                .await;
        }
        Command::Render {
            id,
            mode,
            camera,
            width,
            height,
            exposure,
            tonemap,
        } => {
            let camera = match camera.to_camera() {
                Ok(c) => c,
                Err(e) => return drop(reply.send(error_frame(&e)).await),
            };
            if !(16..=2048).contains(&width) || !(16..=2048).contains(&height) {
                return drop(
                    reply
                        .send(error_frame("render width and height must be 16 to 2048"))
                        .await,
                );
            }
            if exposure.is_some_and(|e| !e.is_finite()) {
                return drop(reply.send(error_frame("exposure must be finite")).await);
            }
            if app.rendering.swap(true, Ordering::SeqCst) {
                return drop(reply.send(error_frame("a render is in progress")).await);
            }
            let (hub, reply, busy) = (hub.clone(), reply.clone(), app.rendering.clone());
            tokio::spawn(async move {
                let _ = reply
                    .send(text(json!({"type": "status", "text": format!("rendering {mode}…")})))
                    .await;
                // Monte Carlo modes first send a quick preview (a quarter of the size, 4 samples).
                let preview = matches!(mode, RenderMode::Path | RenderMode::Gather) && width >= 64 && height >= 64;
                let (hub2, reply2) = (hub.clone(), reply.clone());
                let job = tokio::task::spawn_blocking(move || {
                    let session = lock(&hub2.session);
                    let exposure = exposure.map_or(radiosity::Exposure::Auto, radiosity::Exposure::Ev);
                    let tonemap = tonemap.unwrap_or(radiosity::ToneMap::Clamp);
                    let render = |width: u32, height: u32, samples: u32| {
                        let settings = ImageSettings {
                            mode,
                            width,
                            height,
                            path_samples: samples,
                            gather_rays: samples.min(64),
                            ..ImageSettings::default()
                        }
                        .with_display(&session.settings().display);
                        let image = session.render(&camera, &settings).map_err(|e| e.to_string())?;
                        image
                            .encode(std::path::Path::new("view.png"), exposure, tonemap)
                            .map_err(|e| e.to_string())
                    };
                    let t = std::time::Instant::now();
                    if preview {
                        let png = render(width / 4, height / 4, 4)?;
                        let _ = reply2.blocking_send(Message::Binary(protocol::image_frame(id, &png).into()));
                    }
                    let png = render(width, height, 64)?;
                    Ok::<_, String>((png, t.elapsed().as_secs_f64()))
                })
                .await;
                busy.store(false, Ordering::SeqCst);
                let m = match job {
                    Ok(Ok((png, seconds))) => {
                        let _ = reply
                            .send(text(
                                json!({"type": "rendered", "id": id, "mode": mode, "seconds": seconds}),
                            ))
                            .await;
                        Message::Binary(protocol::image_frame(id, &png).into())
                    }
                    Ok(Err(e)) => error_frame(&format!("render failed: {e}")),
                    Err(_) => error_frame("render failed"),
                };
                let _ = reply.send(m).await;
            });
        }
    }
}

/// The server's own values of element `e`.
fn element(hub: &Hub, e: usize) -> Message {
    let session = lock(&hub.session);
    let mesh = session.mesh();
    let Some(el) = mesh.elements.get(e) else {
        return error_frame(&format!("no element {e}: the mesh has {}", mesh.elements.len()));
    };
    let solution = session.solution();
    let photometric = session.scene().photometric;
    text(json!({
        "type": "element",
        "id": e,
        "b": solution.radiosity[e].to_array(),
        "b_ambient": solution.display_radiosity(mesh, e, true).to_array(),
        "h": protocol::irradiance_in_units(solution.irradiance[e], photometric),
        "area": el.area,
        "reflectance": el.reflectance.to_array(),
        "surface": el.surface.0,
    }))
}

/// The address a `SocketAddr` is served under, for the URL.
pub fn url(addr: SocketAddr, token: Option<&str>) -> String {
    let host = if addr.ip().is_unspecified() {
        "127.0.0.1".to_string()
    } else {
        addr.ip().to_string()
    };
    let host = if host.contains(':') { format!("[{host}]") } else { host };
    match token {
        Some(t) => format!("http://{host}:{}/?token={t}", addr.port()),
        None => format!("http://{host}:{}/", addr.port()),
    }
}
