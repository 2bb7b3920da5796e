//! The server's defences, over real sockets: only embedded assets are served (traversal paths
//! get 404 and never a file), the token is required with `--listen`, foreign Host and Origin
//! headers are refused, and hostile WebSocket messages get error frames (oversized ones close
//! that connection) while the server goes on serving.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use radiosity::{Session, StageSettings, scene::builtin::builtin};
use radiosity_viewer::{Viewer, ViewerConfig};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_tungstenite::tungstenite::{Message, client::IntoClientRequest};

/// A coarse Cornell box (a few hundred elements: quick to mesh and solve).
fn session() -> Session {
    let mut desc = builtin("cornell-box").unwrap();
    desc.settings.element_size = 0.2;
    desc.settings.patch_size = 0.2;
    let settings = StageSettings::from_file(&desc.settings);
    Session::new(desc, &settings).unwrap()
}

struct Running {
    addr: SocketAddr,
    token: Option<String>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    task: tokio::task::JoinHandle<()>,
}

impl Running {
    async fn stop(mut self) {
        let _ = self.stop.take().unwrap().send(());
        tokio::time::timeout(Duration::from_secs(30), self.task)
            .await
            .expect("the server stops when asked")
            .unwrap();
    }
}

async fn start(listen: Option<IpAddr>) -> Running {
    let config = ViewerConfig {
        listen,
        port: 0,
        name: "test".into(),
    };
    let viewer = Viewer::bind(session(), &config).await.unwrap();
    let (addr, token) = (viewer.addr, viewer.token.clone());
    let (stop, stopped) = tokio::sync::oneshot::channel();
    let task = tokio::spawn(async move {
        viewer
            .run(async {
                let _ = stopped.await;
            })
            .await
            .unwrap()
    });
    Running {
        addr,
        token,
        stop: Some(stop),
        task,
    }
}

/// A raw HTTP/1.1 GET (the path sent byte for byte, no normalisation): (status, whole response).
async fn get(port: u16, path: &str, headers: &str) -> (u16, String) {
    let mut s = tokio::net::TcpStream::connect(("127.0.0.1", port)).await.unwrap();
    let has_host = headers.to_ascii_lowercase().contains("host:");
    let host = if has_host {
        String::new()
    } else {
        format!("Host: 127.0.0.1:{port}\r\n")
    };
    let request = format!("GET {path} HTTP/1.1\r\n{host}{headers}Connection: close\r\n\r\n");
    s.write_all(request.as_bytes()).await.unwrap();
    let mut response = Vec::new();
    s.read_to_end(&mut response).await.unwrap();
    let text = String::from_utf8_lossy(&response).to_string();
    let status = text.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (status, text)
}

#[tokio::test]
async fn only_embedded_assets_are_served() {
    let server = start(None).await;
    let port = server.addr.port();
    let (status, page) = get(port, "/", "").await;
    assert_eq!(status, 200);
    assert!(page.to_ascii_lowercase().contains("content-type: text/html"));
    let (status, app) = get(port, "/app.js", "").await;
    assert_eq!(status, 200);
    assert!(app.to_ascii_lowercase().contains("content-type: text/javascript"));
    for path in [
        "/../../etc/passwd",
        "/%2e%2e/%2e%2e/etc/passwd",
        "/..%2f..%2f..%2fetc%2fpasswd",
        "//etc/passwd",
        "/app.js/../../../../etc/passwd",
        "/static/../Cargo.toml",
        "/app.js%00.html",
        "/C:%5cWindows%5cwin.ini",
    ] {
        let (status, body) = get(port, path, "").await;
        assert_eq!(status, 404, "{path} must not be found:\n{body}");
        assert!(!body.contains("root:"), "{path} served a file");
    }
    server.stop().await;
}

#[tokio::test]
async fn a_foreign_host_or_origin_is_refused_on_loopback() {
    let server = start(None).await;
    let port = server.addr.port();
    // DNS rebinding: a page of evil.example resolved to 127.0.0.1.
    assert_eq!(get(port, "/", "Host: evil.example\r\n").await.0, 403);
    let mut request = format!("ws://127.0.0.1:{port}/ws").into_client_request().unwrap();
    request
        .headers_mut()
        .insert("Origin", "http://evil.example".parse().unwrap());
    assert!(
        tokio_tungstenite::connect_async(request).await.is_err(),
        "cross-origin WebSocket"
    );
    server.stop().await;
}

#[tokio::test]
async fn listening_beyond_loopback_needs_the_token() {
    // 0.0.0.0: every interface; the test reaches it through the loopback.
    let server = start(Some(IpAddr::V4(Ipv4Addr::UNSPECIFIED))).await;
    let port = server.addr.port();
    let token = server.token.clone().expect("a token with --listen");
    assert!(token.len() >= 32, "128 random bits");
    assert_eq!(get(port, "/", "").await.0, 403);
    assert_eq!(get(port, "/app.js", "").await.0, 403);
    assert_eq!(get(port, "/?token=wrong", "").await.0, 403);
    let wrong_length = &token[..token.len() - 1];
    assert_eq!(get(port, &format!("/?token={wrong_length}"), "").await.0, 403);
    let (status, response) = get(port, &format!("/?token={token}"), "").await;
    assert_eq!(status, 200);
    assert!(
        response.contains(&format!("radiosity_token={token}")),
        "sets the cookie"
    );
    // The page's module imports carry the cookie, not the query.
    let cookie = format!("Cookie: radiosity_token={token}\r\n");
    assert_eq!(get(port, "/app.js", &cookie).await.0, 200);
    assert!(
        tokio_tungstenite::connect_async(format!("ws://127.0.0.1:{port}/ws"))
            .await
            .is_err(),
        "WebSocket without the token"
    );
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://127.0.0.1:{port}/ws?token={token}"))
        .await
        .expect("WebSocket with the token");
    assert!(next_text(&mut ws).await.contains("\"hello\""));
    server.stop().await;
}

type Ws = tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// The next text message (binary frames skipped).
async fn next_text(ws: &mut Ws) -> String {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(60), ws.next())
            .await
            .expect("a message within a minute")
            .expect("the connection stays open")
            .expect("a valid frame");
        if let Message::Text(t) = m {
            return t.to_string();
        }
    }
}

/// The next text message of `kind` (others skipped).
async fn next_of(ws: &mut Ws, kind: &str) -> serde_json::Value {
    loop {
        let v: serde_json::Value = serde_json::from_str(&next_text(ws).await).unwrap();
        if v["type"] == kind {
            return v;
        }
    }
}

#[tokio::test]
async fn hostile_messages_get_error_frames_and_the_server_goes_on() {
    let server = start(None).await;
    let url = format!("ws://127.0.0.1:{}/ws", server.addr.port());
    let (mut ws, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
    let hello = next_of(&mut ws, "hello").await;
    // The mesh the page gets is the one the library makes of the same scene and settings.
    assert_eq!(hello["elements"], session().mesh().elements.len());
    let hostile: Vec<Message> = vec![
        Message::text("not json at all"),
        Message::text("{\"cmd\":"),
        Message::text(r#"{"cmd":"delete_everything"}"#),
        Message::text(r#"{"cmd":"pause","path":"/etc/passwd"}"#),
        Message::text(r#"{"cmd":"restart","solver":"rm -rf /"}"#),
        Message::text(r#"{"cmd":"restart","element_size":-1}"#),
        Message::text(r#"{"cmd":"element","id":4000000000}"#),
        Message::text(r#"{"cmd":"element","id":-1}"#),
        Message::text(r#"[1,2,3]"#),
        Message::text(
            r#"{"cmd":"render","id":1,"mode":"radiosity","width":100000,"height":64,"exposure":null,"tonemap":null,
               "camera":{"name":"x","position":[0,0,0],"look_at":[0,0,-1],"up":[0,1,0],"fov_deg":40}}"#,
        ),
        Message::text(
            r#"{"cmd":"render","id":1,"mode":"radiosity","width":64,"height":64,"exposure":null,"tonemap":null,
               "camera":{"name":"x","position":[0,0,0],"look_at":[0,0,0],"up":[0,1,0],"fov_deg":40}}"#,
        ),
        Message::binary(vec![0u8; 64]),
    ];
    let count = hostile.len();
    for m in hostile {
        ws.send(m).await.unwrap();
    }
    for k in 0..count {
        let e = next_of(&mut ws, "error").await;
        assert!(e["text"].as_str().is_some_and(|t| !t.is_empty()), "error {k} says why");
    }
    // The same connection still answers.
    ws.send(Message::text(r#"{"cmd":"element","id":0}"#)).await.unwrap();
    let element = next_of(&mut ws, "element").await;
    assert_eq!(element["id"], 0);
    // An oversized message closes that connection, not the server.
    let big = format!(r#"{{"cmd":"pause","pad":"{}"}}"#, "x".repeat(1 << 20));
    let _ = ws.send(Message::text(big)).await;
    let closed = tokio::time::timeout(Duration::from_secs(30), async {
        loop {
            match ws.next().await {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return true,
                Some(Ok(_)) => {}
            }
        }
    })
    .await;
    assert_eq!(closed, Ok(true), "the oversized message ends the connection");
    let (mut again, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
    assert!(next_text(&mut again).await.contains("\"hello\""));
    server.stop().await;
}
