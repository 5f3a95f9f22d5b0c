//! `rig watch --foxglove ADDR:PORT`: the RigState stream served live over the Foxglove
//! WebSocket protocol (ws-protocol v1, subprotocols `foxglove.sdk.v1` and
//! `foxglove.websocket.v1`), on the same topic and with the same field names as the `/rig/state`
//! channel of `rig log`'s MCAP files — so one Foxglove layout serves a live rig and a recording.
//! Live is JSON with a JSON Schema: any client reads it without a schema parser.
//!
//! The server is bounded in everything a client controls, because a client is anyone who can
//! reach the port:
//! - **Connections**: at most [`LiveOptions::max_clients`] at once (handshakes in progress
//!   count); one more is answered `503 Service Unavailable` with the reason, and a flood beyond
//!   a few refusals in flight is closed unanswered.
//! - **Per-client queue**: at most [`LiveOptions::queue_states`] states wait for a client; a
//!   client that reads slower loses the oldest, counted, and is told so by a protocol `status`
//!   warning (in band, before the next state it gets; at most once a second). The queue holds shared handles of one encoded state (encoded once
//!   for all clients), so a slow client costs pointers, not copies.
//! - **Messages from a client**: 64 KiB at most; anything but subscribe/unsubscribe is answered
//!   with a status message and otherwise ignored.
//! - **Reception**: `rig watch` receives from iceoryx2 on its own thread and only hands each
//!   state over to the server's thread through a bounded channel (never waiting); the server's
//!   thread encodes and fans out. Clients can slow the server's thread, never the reception.
//! - **Binding**: loopback unless `--allow-remote`; the protocol has no authentication, so a
//!   remote viewer is better served through an SSH tunnel (`ssh -L 8765:127.0.0.1:8765 rig`).
//!
//! The official Foxglove SDK served this stream before: it has no connection limit, does not
//! count (or tell) what a slow client's queue drops, and copied every message into every
//! client's queue — 50 clients that never read held 16 MB each. The protocol subset served
//! here (serverInfo, advertise, subscribe, unsubscribe, messageData, status) is a few hundred
//! lines on tokio-tungstenite, the WebSocket crate the SDK itself is built on.

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use tokio::sync::{Notify, mpsc, watch};
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::tungstenite::{Bytes, Message, http};

use crate::daemon::state::{RigState, STATE_VERSION};
use crate::recording::mcapfile::{STATE_TOPIC, state_schema};

/// The subprotocols served, in order of preference.
const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];
/// The one channel's ID.
const CHANNEL_ID: u64 = 1;
/// A client's handshake (and a refused one's) must be done within this.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// Refusals answered at once; connections beyond are closed unanswered.
const MAX_REFUSING: usize = 8;
/// Largest message a client may send.
const MAX_CLIENT_MESSAGE: usize = 64 << 10;
/// States the reception thread may be ahead of the server's thread.
const HANDOVER_STATES: usize = 4096;
/// Most clients one may allow: each is a task and a queue.
pub const MAX_CLIENTS: usize = 256;
/// Longest queue one may allow: 100 s at 1 kHz.
pub const MAX_QUEUE_STATES: usize = 100_000;
/// At stop: time for the clients to be sent what is queued for them.
const DRAIN_TIMEOUT: Duration = Duration::from_secs(2);

/// The server's limits.
#[derive(Debug, Clone, Copy)]
pub struct LiveOptions {
    /// Clients connected at once.
    pub max_clients: usize,
    /// States queued per client before the oldest is dropped (1000: 1 s at 1 kHz).
    pub queue_states: usize,
    /// Bind an address other than loopback.
    pub allow_remote: bool,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self { max_clients: 4, queue_states: 1000, allow_remote: false }
    }
}

/// Why the live server did not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address is not HOST:PORT.
    #[error("--foxglove {0:?}: expected HOST:PORT (e.g. 127.0.0.1:8765; port 0 picks a free one)")]
    Address(String),
    /// A non-loopback address without `--allow-remote`.
    #[error(
        "--foxglove {0}: not a loopback address; the Foxglove protocol has no authentication, so anyone who reaches the port sees the rig: add --allow-remote to serve it anyway, or keep 127.0.0.1 and tunnel (ssh -L 8765:127.0.0.1:8765 HOST)"
    )]
    Remote(String),
    /// A limit out of its range.
    #[error("--foxglove-{0} must be in [1, {1}]")]
    Limit(&'static str, usize),
    /// Could not bind or start.
    #[error("Foxglove WebSocket server on {addr}: {source}")]
    Server {
        /// Where it was to listen.
        addr: String,
        /// The OS's error.
        #[source]
        source: std::io::Error,
    },
}

/// What the server did, at its end.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LiveCounts {
    /// States sent to at least one subscribed client.
    pub sent: u64,
    /// States the server's thread was too far behind to take (none in any test so far).
    pub behind: u64,
    /// States dropped from slow clients' queues, over all clients.
    pub dropped: u64,
    /// Connections refused by the connection limit.
    pub refused: u64,
}

/// A running Foxglove WebSocket server with the state channel.
pub struct Live {
    handover: Option<mpsc::Sender<(RigState, u64)>>,
    thread: Option<std::thread::JoinHandle<()>>,
    shared: Arc<Shared>,
    port: u16,
    behind: u64,
    /// A remote bind, for the warning.
    pub remote: bool,
}

/// Counters shared by the server's tasks.
#[derive(Default)]
struct Shared {
    sent: AtomicU64,
    dropped: AtomicU64,
    refused: AtomicU64,
    /// Connections holding a slot (handshaking or connected).
    connected: AtomicUsize,
    refusing: AtomicUsize,
}

fn is_loopback(host: &str) -> Option<bool> {
    if host == "localhost" {
        return Some(true);
    }
    let h = host.trim_start_matches('[').trim_end_matches(']');
    h.parse::<std::net::IpAddr>().ok().map(|ip| ip.is_loopback())
}

impl Live {
    /// Starts the server on `addr` (HOST:PORT) on its own thread.
    pub fn start(addr: &str, opts: LiveOptions) -> Result<Self, LiveError> {
        let (host, port) = addr.rsplit_once(':').ok_or_else(|| LiveError::Address(addr.into()))?;
        let _: u16 = port.parse().map_err(|_| LiveError::Address(addr.into()))?;
        if host.is_empty() {
            return Err(LiveError::Address(addr.into()));
        }
        // A name that is not an address could resolve anywhere: remote unless allowed.
        let remote = !is_loopback(host).unwrap_or(false);
        if remote && !opts.allow_remote {
            return Err(LiveError::Remote(addr.into()));
        }
        if !(1..=MAX_CLIENTS).contains(&opts.max_clients) {
            return Err(LiveError::Limit("max-clients", MAX_CLIENTS));
        }
        if !(1..=MAX_QUEUE_STATES).contains(&opts.queue_states) {
            return Err(LiveError::Limit("queue", MAX_QUEUE_STATES));
        }
        let err = |source| LiveError::Server { addr: addr.into(), source };
        let listener = std::net::TcpListener::bind(addr).map_err(err)?;
        listener.set_nonblocking(true).map_err(err)?;
        let port = listener.local_addr().map_err(err)?.port();
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(err)?;
        let (handover, rx) = mpsc::channel(HANDOVER_STATES);
        let shared = Arc::new(Shared::default());
        let server = Server { shared: shared.clone(), opts, hello: Arc::new(Hello::new()) };
        let thread = std::thread::Builder::new()
            .name("foxglove".into())
            .spawn(move || rt.block_on(server.run(listener, rx)))
            .map_err(err)?;
        Ok(Self { handover: Some(handover), thread: Some(thread), shared, port, behind: 0, remote })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Hands one state (log time `log_time_ns`, wall clock) to the server's thread; never
    /// waits (a state the server is too far behind to take is counted in
    /// [`LiveCounts::behind`]).
    pub fn state(&mut self, s: &RigState, log_time_ns: u64) {
        if let Some(tx) = &self.handover
            && tx.try_send((*s, log_time_ns)).is_err()
        {
            self.behind += 1;
        }
    }

    /// Sends what is queued, closes every connection (with a close frame) and stops.
    pub fn stop(mut self) -> LiveCounts {
        self.handover = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        LiveCounts {
            sent: self.shared.sent.load(Ordering::Relaxed),
            behind: self.behind,
            dropped: self.shared.dropped.load(Ordering::Relaxed),
            refused: self.shared.refused.load(Ordering::Relaxed),
        }
    }
}

/// What every client is sent on connecting.
struct Hello {
    server_info: String,
    advertise: String,
}

impl Hello {
    fn new() -> Self {
        let session =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos()).to_string();
        let server_info = serde_json::json!({
            "op": "serverInfo",
            "name": format!("railrig rig {}", env!("CARGO_PKG_VERSION")),
            "capabilities": [],
            "supportedEncodings": [],
            "metadata": { "state_version": STATE_VERSION.to_string() },
            "sessionId": session,
        });
        let advertise = serde_json::json!({
            "op": "advertise",
            "channels": [{
                "id": CHANNEL_ID,
                "topic": STATE_TOPIC,
                "encoding": "json",
                "schemaName": "railrig.RigState",
                "schema": state_schema(),
                "schemaEncoding": "jsonschema",
            }],
        });
        Self { server_info: server_info.to_string(), advertise: advertise.to_string() }
    }
}

/// One client's queue: encoded states waiting to be written to it.
struct Queue {
    /// `(log time, payload)`, oldest first.
    states: Mutex<VecDeque<(u64, Bytes)>>,
    cap: usize,
    /// The client's subscription ID for the channel (u64::MAX: not subscribed).
    subscription: AtomicU64,
    dropped: AtomicU64,
    wake: Notify,
}

const NOT_SUBSCRIBED: u64 = u64::MAX;

impl Queue {
    fn new(cap: usize) -> Self {
        Self {
            states: Mutex::new(VecDeque::with_capacity(cap.min(1024))),
            cap,
            subscription: AtomicU64::new(NOT_SUBSCRIBED),
            dropped: AtomicU64::new(0),
            wake: Notify::new(),
        }
    }

    /// Queues a state if the client is subscribed, dropping the oldest when full.
    fn offer(&self, log_time_ns: u64, payload: &Bytes, shared: &Shared) -> bool {
        if self.subscription.load(Ordering::Relaxed) == NOT_SUBSCRIBED {
            return false;
        }
        {
            let mut q = self.states.lock().unwrap_or_else(PoisonError::into_inner);
            if q.len() >= self.cap {
                q.pop_front();
                self.dropped.fetch_add(1, Ordering::Relaxed);
                shared.dropped.fetch_add(1, Ordering::Relaxed);
            }
            q.push_back((log_time_ns, payload.clone()));
        }
        self.wake.notify_one();
        true
    }

    fn pop(&self) -> Option<(u64, Bytes)> {
        self.states.lock().unwrap_or_else(PoisonError::into_inner).pop_front()
    }
}

/// Gives back one of a count (a connection slot, a refusal in flight) when its task ends,
/// however it ends.
struct Held(Arc<Shared>, fn(&Shared) -> &AtomicUsize);
impl Drop for Held {
    fn drop(&mut self) {
        (self.1)(&self.0).fetch_sub(1, Ordering::Relaxed);
    }
}

struct Server {
    shared: Arc<Shared>,
    opts: LiveOptions,
    hello: Arc<Hello>,
}

impl Server {
    async fn run(self, listener: std::net::TcpListener, mut rx: mpsc::Receiver<(RigState, u64)>) {
        let Ok(listener) = tokio::net::TcpListener::from_std(listener) else { return };
        let (stop_tx, stop_rx) = watch::channel(false);
        let mut clients: Vec<Arc<Queue>> = Vec::new();
        let mut tasks = tokio::task::JoinSet::new();
        let mut buf = Vec::with_capacity(2048);
        loop {
            tokio::select! {
                accepted = listener.accept() => {
                    let Ok((stream, peer)) = accepted else {
                        // Out of descriptors, say: wait a little instead of spinning on it.
                        tokio::time::sleep(Duration::from_millis(50)).await;
                        continue;
                    };
                    let _ = stream.set_nodelay(true);
                    if self.shared.connected.load(Ordering::Relaxed) >= self.opts.max_clients {
                        self.shared.refused.fetch_add(1, Ordering::Relaxed);
                        if self.shared.refusing.fetch_add(1, Ordering::Relaxed) < MAX_REFUSING {
                            let guard = Held(self.shared.clone(), |s| &s.refusing);
                            let max = self.opts.max_clients;
                            tasks.spawn(async move {
                                let _ = tokio::time::timeout(HANDSHAKE_TIMEOUT, refuse(stream, max)).await;
                                drop(guard);
                            });
                        } else {
                            self.shared.refusing.fetch_sub(1, Ordering::Relaxed);
                        }
                        continue;
                    }
                    self.shared.connected.fetch_add(1, Ordering::Relaxed);
                    let slot = Held(self.shared.clone(), |s| &s.connected);
                    let queue = Arc::new(Queue::new(self.opts.queue_states));
                    clients.push(queue.clone());
                    let (hello, stop) = (self.hello.clone(), stop_rx.clone());
                    tasks.spawn(async move {
                        serve_client(stream, peer, queue, hello, stop).await;
                        drop(slot);
                    });
                }
                state = rx.recv() => {
                    let Some((s, log_time_ns)) = state else { break };
                    buf.clear();
                    if serde_json::to_writer(&mut buf, &s).is_err() {
                        continue;
                    }
                    let payload = Bytes::copy_from_slice(&buf);
                    // A client whose task has ended holds no queue for anyone to read.
                    clients.retain(|q| Arc::strong_count(q) > 1);
                    let mut any = false;
                    for q in &clients {
                        any |= q.offer(log_time_ns, &payload, &self.shared);
                    }
                    if any {
                        self.shared.sent.fetch_add(1, Ordering::Relaxed);
                    }
                }
                // Ended clients' tasks are reaped as they go.
                Some(_) = tasks.join_next(), if !tasks.is_empty() => {}
            }
        }
        // The reception ended: every client is sent what is queued for it, then closed.
        let _ = stop_tx.send(true);
        let _ = tokio::time::timeout(DRAIN_TIMEOUT + Duration::from_millis(500), async {
            while tasks.join_next().await.is_some() {}
        })
        .await;
        tasks.abort_all();
    }
}

fn ws_config() -> WebSocketConfig {
    // Small buffers: 4 KiB read (clients send little), 16 KiB before a write goes out; the
    // write buffer may not grow past 1 MiB (a write error otherwise buffers without end).
    WebSocketConfig::default()
        .read_buffer_size(4 << 10)
        .write_buffer_size(16 << 10)
        .max_write_buffer_size(1 << 20)
        .max_message_size(Some(MAX_CLIENT_MESSAGE))
        .max_frame_size(Some(MAX_CLIENT_MESSAGE))
}

/// Answers a connection over the limit with `503` and the reason.
async fn refuse(stream: tokio::net::TcpStream, max: usize) {
    let reason = format!("railrig rig watch: connection limit reached ({max} clients; --foxglove-max-clients)");
    let _ = tokio_tungstenite::accept_hdr_async_with_config(
        stream,
        move |_: &Request, _: Response| -> Result<Response, ErrorResponse> {
            Err(error_response(http::StatusCode::SERVICE_UNAVAILABLE, reason))
        },
        Some(ws_config()),
    )
    .await;
}

/// An HTTP refusal whose body is the reason (with its length, so that clients read it).
fn error_response(code: http::StatusCode, reason: String) -> ErrorResponse {
    let mut r = ErrorResponse::new(None);
    *r.status_mut() = code;
    if let Ok(len) = http::HeaderValue::from_str(&reason.len().to_string()) {
        r.headers_mut().insert(http::header::CONTENT_LENGTH, len);
    }
    if let Ok(text) = http::HeaderValue::from_str("text/plain; charset=utf-8") {
        r.headers_mut().insert(http::header::CONTENT_TYPE, text);
    }
    *r.body_mut() = Some(reason);
    r
}

fn status(level: u8, message: &str) -> Message {
    Message::text(serde_json::json!({ "op": "status", "level": level, "message": message }).to_string())
}

/// One client, from its handshake to its close.
async fn serve_client(
    stream: tokio::net::TcpStream,
    peer: SocketAddr,
    queue: Arc<Queue>,
    hello: Arc<Hello>,
    mut stop: watch::Receiver<bool>,
) {
    let handshake = tokio_tungstenite::accept_hdr_async_with_config(stream, Negotiate, Some(ws_config()));
    let Ok(Ok(ws)) = tokio::time::timeout(HANDSHAKE_TIMEOUT, handshake).await else { return };
    let (mut tx, mut rx) = ws.split();
    let mut deadline = stop.clone();
    let session = async {
        tx.send(Message::text(hello.server_info.clone())).await?;
        tx.send(Message::text(hello.advertise.clone())).await?;
        let mut told = Told::default();
        loop {
            tokio::select! {
                msg = rx.next() => match msg {
                    Some(Ok(Message::Text(t))) => {
                        if let Some(reply) = on_client_message(t.as_str(), &queue) {
                            tx.send(reply).await?;
                        }
                    }
                    Some(Ok(Message::Binary(_))) => {
                        tx.send(status(2, "this server takes no client messages but subscribe and unsubscribe")).await?;
                    }
                    Some(Ok(Message::Close(_))) | None => return Ok(()),
                    Some(Ok(_)) => {}
                    Some(Err(e)) => return Err(e),
                },
                () = queue.wake.notified() => {
                    write_queued(&mut tx, &queue, &mut told, false).await?;
                }
                _ = stop.changed() => {
                    write_queued(&mut tx, &queue, &mut told, true).await?;
                    tx.send(Message::Close(None)).await?;
                    return Ok(());
                }
            }
        }
    };
    // At stop a client that does not read is given DRAIN_TIMEOUT, then dropped.
    let cut = async move {
        let _ = deadline.wait_for(|s| *s).await;
        tokio::time::sleep(DRAIN_TIMEOUT).await;
    };
    let r: Result<(), tokio_tungstenite::tungstenite::Error> = tokio::select! {
        r = session => r,
        () = cut => Ok(()),
    };
    if let Err(e) = r {
        tracing::debug!("Foxglove client {peer}: {e}");
    }
}

/// What a client has been told of its drops.
struct Told {
    dropped: u64,
    at: std::time::Instant,
}

impl Default for Told {
    fn default() -> Self {
        Self { dropped: 0, at: std::time::Instant::now() }
    }
}

impl Told {
    /// A status warning, in band before the next state, if states were dropped since the last
    /// one and a second has passed (or `now`).
    fn news(&mut self, queue: &Queue, now: bool) -> Option<Message> {
        let dropped = queue.dropped.load(Ordering::Relaxed);
        if dropped <= self.dropped || !(now || self.at.elapsed() >= Duration::from_secs(1)) {
            return None;
        }
        let m = format!(
            "{} states dropped for this client: it reads slower than the stream ({dropped} in all)",
            dropped - self.dropped
        );
        self.dropped = dropped;
        self.at = std::time::Instant::now();
        Some(status(1, &m))
    }
}

/// Writes every queued state as a messageData frame: opcode 1, subscription ID (u32 LE), log
/// time (u64 LE), payload; a status warning goes before them when states were dropped. Only a
/// client that reads can be told: one that does not is never written to again once its socket
/// is full.
async fn write_queued<S>(
    tx: &mut S,
    queue: &Queue,
    told: &mut Told,
    last: bool,
) -> Result<(), tokio_tungstenite::tungstenite::Error>
where
    S: futures_util::Sink<Message, Error = tokio_tungstenite::tungstenite::Error> + Unpin,
{
    let mut wrote = false;
    while let Some((log_time_ns, payload)) = queue.pop() {
        if let Some(news) = told.news(queue, false) {
            tx.feed(news).await?;
        }
        let sub = queue.subscription.load(Ordering::Relaxed);
        let Ok(sub) = u32::try_from(sub) else { continue };
        let mut frame = Vec::with_capacity(13 + payload.len());
        frame.push(0x01);
        frame.extend_from_slice(&sub.to_le_bytes());
        frame.extend_from_slice(&log_time_ns.to_le_bytes());
        frame.extend_from_slice(&payload);
        tx.feed(Message::Binary(frame.into())).await?;
        wrote = true;
    }
    if last && let Some(news) = told.news(queue, true) {
        tx.feed(news).await?;
        wrote = true;
    }
    if wrote {
        tx.flush().await?;
    }
    Ok(())
}

/// Subscribe and unsubscribe; anything else is answered with a status message.
fn on_client_message(text: &str, queue: &Queue) -> Option<Message> {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return Some(status(2, "not a JSON message of the Foxglove WebSocket protocol"));
    };
    match v.get("op").and_then(serde_json::Value::as_str) {
        Some("subscribe") => {
            let subs = v.get("subscriptions").and_then(serde_json::Value::as_array)?;
            for s in subs {
                let channel = s.get("channelId").and_then(serde_json::Value::as_u64);
                let id = s.get("id").and_then(serde_json::Value::as_u64).and_then(|i| u32::try_from(i).ok());
                match (channel, id) {
                    (Some(CHANNEL_ID), Some(id)) => queue.subscription.store(u64::from(id), Ordering::Relaxed),
                    _ => {
                        return Some(status(
                            2,
                            &format!(
                                "subscribe: no channel {channel:?} (the one channel is {CHANNEL_ID}, {STATE_TOPIC})"
                            ),
                        ));
                    }
                }
            }
            None
        }
        Some("unsubscribe") => {
            let ids = v.get("subscriptionIds").and_then(serde_json::Value::as_array)?;
            if ids.iter().any(|i| i.as_u64() == Some(queue.subscription.load(Ordering::Relaxed))) {
                queue.subscription.store(NOT_SUBSCRIBED, Ordering::Relaxed);
                queue.states.lock().unwrap_or_else(PoisonError::into_inner).clear();
            }
            None
        }
        Some(op) => Some(status(1, &format!("op {op:?} is not served here (subscribe and unsubscribe are)"))),
        None => Some(status(2, "a message without \"op\"")),
    }
}

/// The handshake's answer: the first of [`SUBPROTOCOLS`] the client offers, or a refusal.
struct Negotiate;

impl tokio_tungstenite::tungstenite::handshake::server::Callback for Negotiate {
    fn on_request(self, request: &Request, mut response: Response) -> Result<Response, ErrorResponse> {
        let offered: Vec<&str> = request
            .headers()
            .get_all(http::header::SEC_WEBSOCKET_PROTOCOL)
            .iter()
            .filter_map(|h| h.to_str().ok())
            .flat_map(|h| h.split(','))
            .map(str::trim)
            .collect();
        let Some(chosen) = SUBPROTOCOLS.iter().find(|p| offered.contains(p)) else {
            let why = format!(
                "railrig rig watch speaks the Foxglove WebSocket protocol: offer subprotocol {}",
                SUBPROTOCOLS.join(" or ")
            );
            return Err(error_response(http::StatusCode::BAD_REQUEST, why));
        };
        response.headers_mut().insert(http::header::SEC_WEBSOCKET_PROTOCOL, http::HeaderValue::from_static(chosen));
        Ok(response)
    }
}
