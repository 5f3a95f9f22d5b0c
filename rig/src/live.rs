//! `rig watch --foxglove ADDR:PORT`: the RigState stream served live over the Foxglove
//! WebSocket protocol by the official Foxglove SDK, on the same topic and with the same field
//! names as the `/rig/state` channel of `rig log`'s MCAP files — so one Foxglove layout serves a
//! live rig and a recording. Live is JSON with a JSON Schema (the files are CDR since stop 42):
//! any client reads it without a schema parser, and it carries one client's volume.

use std::sync::Arc;

use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};

use crate::recording::mcapfile::{STATE_TOPIC, state_schema};
use crate::state::{RigState, STATE_VERSION};

/// Why the live server did not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address is not HOST:PORT.
    #[error("--foxglove {0:?}: expected HOST:PORT (e.g. 127.0.0.1:8765; port 0 picks a free one)")]
    Address(String),
    /// The SDK refused the channel or could not bind.
    #[error("Foxglove WebSocket server on {addr}: {source}")]
    Server {
        /// Where it was to listen.
        addr: String,
        /// The SDK's error.
        #[source]
        source: foxglove::FoxgloveError,
    },
}

/// A running Foxglove WebSocket server with the state channel.
pub struct Live {
    /// Held: the channel and the server's sink live in it.
    _ctx: Arc<Context>,
    server: WebSocketServerHandle,
    state: Arc<RawChannel>,
    buf: Vec<u8>,
    /// States sent to at least one subscribed client.
    pub sent: u64,
}

impl Live {
    /// Starts the server on `addr` (HOST:PORT) with its own runtime (the SDK's).
    pub fn start(addr: &str) -> Result<Self, LiveError> {
        let (host, port) = addr.rsplit_once(':').ok_or_else(|| LiveError::Address(addr.into()))?;
        let port: u16 = port.parse().map_err(|_| LiveError::Address(addr.into()))?;
        if host.is_empty() {
            return Err(LiveError::Address(addr.into()));
        }
        let err = |source| LiveError::Server { addr: addr.into(), source };
        let ctx = Context::new();
        let state = ctx
            .channel_builder(STATE_TOPIC)
            .message_encoding("json")
            .schema(Schema::new("railrig.RigState", "jsonschema", state_schema().into_bytes()))
            .add_metadata("state_version", &STATE_VERSION.to_string())
            .build_raw()
            .map_err(err)?;
        let server = WebSocketServer::new()
            .context(&ctx)
            .name(format!("railrig rig {}", env!("CARGO_PKG_VERSION")))
            .bind(host, port)
            // Per client: 16 s of states at 1 kHz before a slow client starts to lose the oldest.
            .message_backlog_size(16_384)
            .start_blocking()
            .map_err(err)?;
        Ok(Self { _ctx: ctx, server, state, buf: Vec::with_capacity(2048), sent: 0 })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.server.port()
    }

    /// Sends one state (log time `log_time_ns`, wall clock) to the subscribed clients; encodes
    /// nothing while nobody is subscribed.
    pub fn state(&mut self, s: &RigState, log_time_ns: u64) {
        if !self.state.has_sinks() {
            return;
        }
        self.buf.clear();
        if serde_json::to_writer(&mut self.buf, s).is_ok() {
            self.state.log_with_meta(&self.buf, PartialMetadata::with_log_time(log_time_ns));
            self.sent += 1;
        }
    }

    /// Stops the server (clients are told the connection closes).
    pub fn stop(self) {
        let _ = self.server.stop();
    }
}
