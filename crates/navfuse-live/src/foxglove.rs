//! Foxglove out: the solution live in the Foxglove app, over the Foxglove WebSocket protocol
//! (subprotocol `foxglove.websocket.v1`), with the messages `replay --out FILE.mcap` writes
//! (`navfuse_logs::ros::out::json_channels`): `/navfuse/fix` (foxglove.LocationFix, the Map
//! panel), `/tf` (foxglove.FrameTransform `map` -> `base_link`) and `/navfuse/pose`
//! (foxglove.PoseInFrame, the 3D panel), `/navfuse/status` (navfuse.Status: filter status,
//! GNSS test ratios, std; a Plot panel). JSON-encoded with their JSON schemas in the
//! advertisement, at `rate_hz` of solution time. `map` is ENU from the first row sent.
//!
//! ```toml
//! [sinks.foxglove]
//! listen = "127.0.0.1:8765"   # the default: loopback only
//! rate_hz = 10.0
//! max_clients = 4
//! ```
//!
//! In the Foxglove app: "Open connection", Foxglove WebSocket, `ws://127.0.0.1:8765`. Another
//! address than loopback (e.g. `"0.0.0.0:8765"` for a laptop on the vehicle's network) is used
//! only when it is written in `listen`; anyone who reaches it then sees the solution.
//!
//! The navigation never waits for a client: each client has its own thread and a bounded
//! queue ([`QUEUE_ROWS`]); a message that finds the queue full, or the client's write
//! buffer over [`MAX_WRITE_BUFFER`], is dropped and counted; a client that has not taken its
//! backlog for [`STALL_LIMIT`] (a vanished peer, or one too slow for the rate) is disconnected
//! and counted. A client that goes away ends its thread; the run goes on.
//!
//! Why the protocol is written here and not taken from the Foxglove SDK crate (`foxglove`):
//! every SDK release with the WebSocket server (0.6 to 0.30, features `live_visualization` or
//! `websocket`) requires serde_with >= 3.12 (>= 3.14 from 0.12 on), and `nmea` 0.8 (this
//! crate's NMEA parser, its newest release; 0.7 pins ~3.9) pins serde_with ~3.11 as an
//! optional dependency. Cargo's lock-file resolution counts optional dependencies (nmea's
//! `serde_with?/std` is a weak feature, still resolved), so no SDK server version and nmea 0.8
//! resolve together (`cargo generate-lockfile` fails for each). The server side of the
//! protocol that a solution stream needs is small: server info and advertisement as JSON text
//! frames, subscribe / unsubscribe from the client, and binary message-data frames. The
//! WebSocket itself (handshake, framing, masking, ping/pong, close) is the `tungstenite`
//! crate's, synchronous, so no async runtime comes with it.

use crate::LiveError;
use navfuse_config::ConfigError;
use navfuse_filter::SolutionRow;
use navfuse_logs::ros::out::{json_channels, stamp_ns, JsonMessages, SolutionMsg};
use serde::Deserialize;
use std::collections::hash_map::Entry;
use std::collections::HashMap;
use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

/// The WebSocket subprotocol (Foxglove WebSocket protocol v1).
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Solution rows (four messages each, about 1.3 kB) waiting for one client; the messages of
/// more are dropped and counted. About 100 s of rows at 10 Hz: the alignment's replay of its
/// buffer (a minute at rest) comes out at once.
pub const QUEUE_ROWS: usize = 1024;
/// Bytes a client's WebSocket may hold unsent; more messages are dropped and counted.
pub const MAX_WRITE_BUFFER: usize = 1 << 20;
/// A client whose socket has not taken its backlog for this long is disconnected.
pub const STALL_LIMIT: Duration = Duration::from_secs(10);
/// Largest message accepted from a client (subscriptions are small).
const MAX_INCOMING: usize = 64 * 1024;
/// A client's thread looks at its socket at least this often.
const POLL: Duration = Duration::from_millis(10);
/// At the end, how long a client's close reply is waited for.
const CLOSE_WAIT: Duration = Duration::from_secs(1);
/// The opening handshake must be done in this time.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(2);
/// The accepting thread looks for new connections this often.
const ACCEPT_POLL: Duration = Duration::from_millis(20);
/// Binary opcode of a message-data frame.
const OP_MESSAGE_DATA: u8 = 0x01;

/// `[sinks.foxglove]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FoxgloveSinkConfig {
    /// `IP:PORT` to listen on (default `127.0.0.1:8765`, loopback only).
    #[serde(default = "default_listen")]
    pub listen: String,
    /// Solution rows sent per second of solution time.
    #[serde(default = "default_rate_hz")]
    pub rate_hz: f64,
    /// Clients served at once; more are refused and counted.
    #[serde(default = "default_max_clients")]
    pub max_clients: usize,
}

fn default_listen() -> String {
    "127.0.0.1:8765".into()
}
fn default_rate_hz() -> f64 {
    10.0
}
fn default_max_clients() -> usize {
    4
}

impl Default for FoxgloveSinkConfig {
    fn default() -> Self {
        FoxgloveSinkConfig {
            listen: default_listen(),
            rate_hz: default_rate_hz(),
            max_clients: default_max_clients(),
        }
    }
}

impl FoxgloveSinkConfig {
    /// The address to listen on, or why `listen` is not one.
    pub fn address(&self) -> Result<SocketAddr, ConfigError> {
        self.listen.trim().parse().map_err(|_| {
            ConfigError::rule(
                "sinks.foxglove.listen",
                format!(
                    "sinks.foxglove.listen = {:?}: expected IP:PORT, such as \"127.0.0.1:8765\" \
                     (loopback) or \"0.0.0.0:8765\" (every interface)",
                    self.listen
                ),
            )
        })
    }

    /// Check the keys; the message names the key.
    pub fn check(&self) -> Result<(), ConfigError> {
        self.address()?;
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(ConfigError::rule(
                "sinks.foxglove.rate_hz",
                "sinks.foxglove.rate_hz must be a positive number of Hz",
            ));
        }
        if !(1..=64).contains(&self.max_clients) {
            return Err(ConfigError::rule(
                "sinks.foxglove.max_clients",
                "sinks.foxglove.max_clients must be in 1..=64",
            ));
        }
        Ok(())
    }

    /// One line for `navfuse config check`.
    pub fn describe(&self) -> String {
        let reach = match self.address() {
            Ok(a) if a.ip().is_loopback() => "loopback only",
            Ok(_) => "reachable from the network: anyone who reaches it sees the solution",
            Err(_) => "not an address",
        };
        format!(
            "sink foxglove: WebSocket ({SUBPROTOCOL}) on ws://{} ({reach}), {} Hz, at most {} \
             clients",
            self.listen.trim(),
            self.rate_hz,
            self.max_clients
        )
    }
}

/// What the sink did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FoxgloveStats {
    /// Clients that completed the handshake.
    pub clients: u64,
    /// Connected now (at the end of a run: 0).
    pub connected: u64,
    /// Connections refused: over `max_clients`, or a failed handshake.
    pub refused: u64,
    /// Clients disconnected because they had not taken their backlog for [`STALL_LIMIT`].
    pub stalled: u64,
    /// Solution rows turned into messages.
    pub rows: u64,
    /// Message-data frames handed to clients' sockets.
    pub sent: u64,
    /// Messages dropped: a client's queue or write buffer full.
    pub dropped: u64,
}

impl FoxgloveStats {
    /// One line for the summary and the status.
    pub fn describe(&self) -> String {
        format!(
            "{} clients ({} connected, {} refused, {} too slow), {} rows, {} messages sent, {} dropped",
            self.clients,
            self.connected,
            self.refused,
            self.stalled,
            self.rows,
            self.sent,
            self.dropped
        )
    }
}

/// The sink's address and counters at the end of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FoxgloveReport {
    pub addr: SocketAddr,
    pub stats: FoxgloveStats,
}

#[derive(Debug, Default)]
struct Counters {
    clients: AtomicU64,
    connected: AtomicU64,
    refused: AtomicU64,
    stalled: AtomicU64,
    sent: AtomicU64,
    dropped: AtomicU64,
}

/// One row's messages for the clients: time (ns) and (channel, JSON payload) per channel. A
/// row is queued whole, so a client subscribing meanwhile gets all of a row's messages or none.
#[derive(Debug)]
struct Outgoing {
    t_ns: u64,
    messages: Vec<(u32, Box<[u8]>)>,
}

/// What the sink and its threads share.
struct Shared {
    counters: Counters,
    quit: AtomicBool,
    /// The queues of the clients past their handshake.
    queues: Mutex<Vec<SyncSender<Arc<Outgoing>>>>,
    threads: Mutex<Vec<JoinHandle<()>>>,
    /// The server info and advertisement every client gets first.
    hello: [String; 2],
    /// Channel ids the advertisement gave.
    channels: Vec<u32>,
    max_clients: u64,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The sink: a listening socket, a thread accepting clients, one thread per client.
pub struct FoxgloveSink {
    shared: Arc<Shared>,
    addr: SocketAddr,
    accept: Option<JoinHandle<()>>,
    period_s: f64,
    next_t: f64,
    json: JsonMessages,
    rows: u64,
}

/// The server info message.
fn server_info(session: &str) -> String {
    serde_json::json!({
        "op": "serverInfo",
        "name": concat!("navfuse ", env!("CARGO_PKG_VERSION")),
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": {},
        "sessionId": session,
    })
    .to_string()
}

/// The advertisement of the solution's channels (ids from 1), and the ids.
fn advertise() -> (String, Vec<u32>) {
    let mut ids = Vec::new();
    let channels: Vec<serde_json::Value> = json_channels()
        .into_iter()
        .zip(1u32..)
        .map(|(c, id)| {
            ids.push(id);
            serde_json::json!({
                "id": id,
                "topic": c.topic,
                "encoding": "json",
                "schemaName": c.schema_name,
                "schema": c.schema.to_string(),
                "schemaEncoding": "jsonschema",
            })
        })
        .collect();
    (
        serde_json::json!({"op": "advertise", "channels": channels}).to_string(),
        ids,
    )
}

/// A message-data frame: opcode 0x01, subscription id (u32 LE), time (u64 LE, ns), payload.
pub fn message_data(subscription: u32, t_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + payload.len());
    f.push(OP_MESSAGE_DATA);
    f.extend_from_slice(&subscription.to_le_bytes());
    f.extend_from_slice(&t_ns.to_le_bytes());
    f.extend_from_slice(payload);
    f
}

/// A status message to a client (level 0 info, 1 warning, 2 error).
fn status(level: u8, message: &str) -> String {
    serde_json::json!({"op": "status", "level": level, "message": message}).to_string()
}

/// A client's subscriptions: channel id -> subscription id.
#[derive(Debug, Default, PartialEq)]
pub struct Subscriptions {
    by_channel: HashMap<u32, u32>,
}

impl Subscriptions {
    /// The subscription id of `channel`, if subscribed.
    pub fn get(&self, channel: u32) -> Option<u32> {
        self.by_channel.get(&channel).copied()
    }

    /// Apply one text message from the client; returns status messages to send back
    /// (warnings for what was not understood).
    pub fn apply(&mut self, text: &str, channels: &[u32]) -> Vec<String> {
        let mut replies = Vec::new();
        let v: serde_json::Value = match serde_json::from_str(text) {
            Ok(v) => v,
            Err(e) => return vec![status(2, &format!("not a JSON message: {e}"))],
        };
        let num = |x: &serde_json::Value| x.as_u64().and_then(|n| u32::try_from(n).ok());
        match v.get("op").and_then(|o| o.as_str()) {
            Some("subscribe") => {
                let subs = v.get("subscriptions").and_then(|s| s.as_array());
                for s in subs.into_iter().flatten() {
                    let (Some(id), Some(ch)) =
                        (s.get("id").and_then(num), s.get("channelId").and_then(num))
                    else {
                        replies.push(status(
                            1,
                            &format!("subscription without id/channelId: {s}"),
                        ));
                        continue;
                    };
                    if !channels.contains(&ch) {
                        replies.push(status(1, &format!("no channel {ch}")));
                    } else if self.by_channel.values().any(|&i| i == id) {
                        replies.push(status(1, &format!("subscription id {id} is in use")));
                    } else {
                        match self.by_channel.entry(ch) {
                            Entry::Occupied(_) => replies
                                .push(status(1, &format!("channel {ch} is subscribed already"))),
                            Entry::Vacant(v) => {
                                v.insert(id);
                            }
                        }
                    }
                }
            }
            Some("unsubscribe") => {
                let ids = v.get("subscriptionIds").and_then(|s| s.as_array());
                for id in ids.into_iter().flatten().filter_map(num) {
                    self.by_channel.retain(|_, i| *i != id);
                }
            }
            Some(op) => replies.push(status(1, &format!("operation {op:?} is not supported"))),
            None => replies.push(status(2, "a message without \"op\"")),
        }
        replies
    }
}

impl FoxgloveSink {
    /// Listen on `cfg.listen` (checked again here: the config may have been built in code).
    pub fn open(cfg: &FoxgloveSinkConfig) -> Result<Self, LiveError> {
        cfg.check()?;
        let addr = cfg.address()?;
        let listener = TcpListener::bind(addr).map_err(|e| LiveError::Write {
            path: format!("sinks.foxglove.listen {addr}"),
            source: e,
        })?;
        let write_err = |e| LiveError::Write {
            path: format!("sinks.foxglove.listen {addr}"),
            source: e,
        };
        let addr = listener.local_addr().map_err(write_err)?;
        listener.set_nonblocking(true).map_err(write_err)?;
        let session = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis())
            .to_string();
        let (adv, channels) = advertise();
        let shared = Arc::new(Shared {
            counters: Counters::default(),
            quit: AtomicBool::new(false),
            queues: Mutex::new(Vec::new()),
            threads: Mutex::new(Vec::new()),
            hello: [server_info(&session), adv],
            channels,
            max_clients: cfg.max_clients as u64,
        });
        let s = shared.clone();
        let accept = std::thread::Builder::new()
            .name("foxglove-accept".into())
            .spawn(move || accept_clients(&listener, &s))
            .map_err(write_err)?;
        Ok(FoxgloveSink {
            shared,
            addr,
            accept: Some(accept),
            period_s: 1.0 / cfg.rate_hz,
            next_t: f64::NEG_INFINITY,
            json: JsonMessages::default(),
            rows: 0,
        })
    }

    /// The address listened on (with the port the system chose for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Offer one solution row; turned into messages when the rate allows, and queued for
    /// every client without waiting.
    pub fn row(&mut self, r: &SolutionRow) {
        if !(r.t_s >= self.next_t && r.nav.lat_rad.is_finite() && r.nav.lon_rad.is_finite()) {
            return;
        }
        // On the rate grid, as the MAVLink sink.
        self.next_t = if self.next_t.is_finite() {
            (self.next_t + self.period_s).max(r.t_s)
        } else {
            r.t_s + self.period_s
        };
        self.rows += 1;
        let (texts, _, _) = self.json.messages(&solution_msg(r));
        let out = Arc::new(Outgoing {
            t_ns: stamp_ns(r.t_s),
            messages: texts
                .into_iter()
                .zip(&self.shared.channels)
                .map(|(t, &channel)| (channel, t.into_bytes().into_boxed_slice()))
                .collect(),
        });
        let n = out.messages.len() as u64;
        let c = &self.shared.counters;
        lock(&self.shared.queues).retain(|q| match q.try_send(out.clone()) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                c.dropped.fetch_add(n, Ordering::Relaxed);
                true
            }
            // The client's thread has ended.
            Err(TrySendError::Disconnected(_)) => false,
        });
    }

    /// The counters so far.
    pub fn stats(&self) -> FoxgloveStats {
        let c = &self.shared.counters;
        FoxgloveStats {
            clients: c.clients.load(Ordering::Relaxed),
            connected: c.connected.load(Ordering::Relaxed),
            refused: c.refused.load(Ordering::Relaxed),
            stalled: c.stalled.load(Ordering::Relaxed),
            rows: self.rows,
            sent: c.sent.load(Ordering::Relaxed),
            dropped: c.dropped.load(Ordering::Relaxed),
        }
    }

    /// Stop: the clients get what their queues hold and a close frame; the threads end.
    pub fn close(mut self) -> FoxgloveStats {
        self.shutdown();
        self.stats()
    }

    fn shutdown(&mut self) {
        self.shared.quit.store(true, Ordering::SeqCst);
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
        // The accepting thread has ended: no thread is added any more.
        let threads = std::mem::take(&mut *lock(&self.shared.threads));
        for t in threads {
            let _ = t.join();
        }
        lock(&self.shared.queues).clear();
    }
}

impl Drop for FoxgloveSink {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// A filter row as the message builder takes it.
fn solution_msg(r: &SolutionRow) -> SolutionMsg {
    SolutionMsg {
        t_s: r.t_s,
        lat_rad: r.nav.lat_rad,
        lon_rad: r.nav.lon_rad,
        height_m: r.nav.height_m,
        v_n_mps: r.nav.v_n,
        q_nb: r.nav.q_nb,
        pos_std_m: r.pos_std_m,
        vel_std_mps: r.vel_std_mps,
        att_std_rad: r.att_std_rad,
        gnss_pos_test_ratio: r.gnss_pos_test_ratio,
        gnss_vel_test_ratio: r.gnss_vel_test_ratio,
        status: r.status.as_str().to_string(),
    }
}

/// The accepting thread: a thread per client, up to the limit.
fn accept_clients(listener: &TcpListener, shared: &Arc<Shared>) {
    while !shared.quit.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, _peer)) => {
                let c = &shared.counters;
                if c.connected.load(Ordering::SeqCst) >= shared.max_clients {
                    c.refused.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                c.connected.fetch_add(1, Ordering::SeqCst);
                let s = shared.clone();
                let t = std::thread::Builder::new()
                    .name("foxglove-client".into())
                    .spawn(move || {
                        serve(stream, &s);
                        s.counters.connected.fetch_sub(1, Ordering::SeqCst);
                    });
                match t {
                    Ok(t) => {
                        let mut threads = lock(&shared.threads);
                        threads.retain(|t| !t.is_finished());
                        threads.push(t);
                    }
                    Err(_) => {
                        c.connected.fetch_sub(1, Ordering::SeqCst);
                        c.refused.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted => {
                std::thread::sleep(ACCEPT_POLL)
            }
            // Out of descriptors and the like: try again later.
            Err(_) => std::thread::sleep(ACCEPT_POLL * 10),
        }
    }
}

/// Did an I/O error only say "not now"?
fn would_block(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io)
        if matches!(io.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted))
}

/// Accept the WebSocket handshake if the client offers the Foxglove subprotocol.
fn handshake(stream: TcpStream) -> Option<WebSocket<TcpStream>> {
    stream.set_nonblocking(false).ok()?;
    stream.set_read_timeout(Some(HANDSHAKE_TIMEOUT)).ok()?;
    stream.set_write_timeout(Some(HANDSHAKE_TIMEOUT)).ok()?;
    let _ = stream.set_nodelay(true);
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_INCOMING))
        .max_frame_size(Some(MAX_INCOMING))
        .write_buffer_size(0)
        .max_write_buffer_size(MAX_WRITE_BUFFER);
    let choose = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let offered = req
            .headers()
            .get_all(tungstenite::http::header::SEC_WEBSOCKET_PROTOCOL)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(','))
            .any(|p| p.trim() == SUBPROTOCOL);
        if offered {
            resp.headers_mut().insert(
                tungstenite::http::header::SEC_WEBSOCKET_PROTOCOL,
                tungstenite::http::HeaderValue::from_static(SUBPROTOCOL),
            );
            Ok(resp)
        } else {
            let mut e = ErrorResponse::new(Some(format!(
                "this server speaks the WebSocket subprotocol {SUBPROTOCOL} only\n"
            )));
            *e.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
            Err(e)
        }
    };
    let ws = tungstenite::accept_hdr_with_config(stream, choose, Some(config)).ok()?;
    // From here on nothing waits on the socket: a write that would block stays in the
    // WebSocket's buffer (up to MAX_WRITE_BUFFER), a read that would block comes back.
    ws.get_ref().set_nonblocking(true).ok()?;
    Some(ws)
}

/// One client: the handshake, the hello, then its subscriptions in and its messages out
/// until it goes away, stalls, or the sink stops.
fn serve(stream: TcpStream, shared: &Shared) {
    let c = &shared.counters;
    let Some(mut ws) = handshake(stream) else {
        c.refused.fetch_add(1, Ordering::Relaxed);
        return;
    };
    c.clients.fetch_add(1, Ordering::Relaxed);
    let (tx, rx) = sync_channel(QUEUE_ROWS);
    for h in &shared.hello {
        match ws.write(Message::text(h.clone())) {
            Ok(()) => {}
            // Written when the socket takes it (the loop below flushes).
            Err(e) if would_block(&e) => {}
            Err(_) => return,
        }
    }
    lock(&shared.queues).push(tx);
    let mut subs = Subscriptions::default();
    let mut caught_up = Instant::now();
    let mut closing: Option<Instant> = None;
    loop {
        if closing.is_none() && shared.quit.load(Ordering::SeqCst) {
            // What is queued goes out first, then the close frame.
            while let Ok(row) = rx.try_recv() {
                if !send_row(&mut ws, &row, &subs, c) {
                    return;
                }
            }
            let _ = ws.close(None);
            closing = Some(Instant::now());
        }
        // Everything the client sent.
        loop {
            match ws.read() {
                Ok(Message::Text(t)) if closing.is_none() => {
                    for reply in subs.apply(t.as_str(), &shared.channels) {
                        let _ = ws.write(Message::text(reply));
                    }
                }
                Ok(_) => {}
                Err(e) if would_block(&e) => break,
                // Closed (by either side), or a protocol error: the client is gone.
                Err(_) => return,
            }
        }
        if let Some(since) = closing {
            // Wait for the client's close reply, a short while.
            if since.elapsed() > CLOSE_WAIT {
                return;
            }
            let _ = ws.flush();
            std::thread::sleep(POLL);
            continue;
        }
        match ws.flush() {
            Ok(()) => caught_up = Instant::now(),
            Err(e) if would_block(&e) => {
                if caught_up.elapsed() > STALL_LIMIT {
                    c.stalled.fetch_add(1, Ordering::Relaxed);
                    return;
                }
            }
            Err(_) => return,
        }
        // The next row, or after POLL another look at the socket.
        match rx.recv_timeout(POLL) {
            Ok(row) => {
                let mut next = Some(row);
                while let Some(row) = next {
                    if !send_row(&mut ws, &row, &subs, c) {
                        return;
                    }
                    next = rx.try_recv().ok();
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            // The sink is gone.
            Err(RecvTimeoutError::Disconnected) => return,
        }
    }
}

/// Hand a row's messages on the subscribed channels to the client's WebSocket; false if the
/// client is gone.
fn send_row(
    ws: &mut WebSocket<TcpStream>,
    row: &Outgoing,
    subs: &Subscriptions,
    c: &Counters,
) -> bool {
    for (channel, payload) in &row.messages {
        let Some(sub) = subs.get(*channel) else {
            continue;
        };
        match ws.write(Message::binary(message_data(sub, row.t_ns, payload))) {
            Ok(()) => {
                c.sent.fetch_add(1, Ordering::Relaxed);
            }
            // The frame waits in the WebSocket's buffer.
            Err(e) if would_block(&e) => {
                c.sent.fetch_add(1, Ordering::Relaxed);
            }
            Err(tungstenite::Error::WriteBufferFull(_)) => {
                c.dropped.fetch_add(1, Ordering::Relaxed);
            }
            Err(_) => return false,
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_data_frame_layout() {
        let f = message_data(0x0102_0304, 0x1122_3344_5566_7788, b"{\"a\":1}");
        assert_eq!(f[0], 0x01);
        assert_eq!(&f[1..5], &[0x04, 0x03, 0x02, 0x01]);
        assert_eq!(&f[5..13], &[0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11]);
        assert_eq!(&f[13..], b"{\"a\":1}");
        assert_eq!(message_data(7, 0, b"").len(), 13);
    }

    #[test]
    fn hello_messages_follow_the_protocol() {
        let info: serde_json::Value = serde_json::from_str(&server_info("1")).expect("json");
        assert_eq!(info["op"], "serverInfo");
        assert!(info["capabilities"]
            .as_array()
            .is_some_and(|c| c.is_empty()));
        let (adv, ids) = advertise();
        assert_eq!(ids, [1, 2, 3, 4]);
        let adv: serde_json::Value = serde_json::from_str(&adv).expect("json");
        assert_eq!(adv["op"], "advertise");
        let ch = adv["channels"].as_array().expect("channels");
        let names: Vec<&str> = ch.iter().filter_map(|c| c["schemaName"].as_str()).collect();
        assert_eq!(
            names,
            [
                "foxglove.LocationFix",
                "foxglove.FrameTransform",
                "foxglove.PoseInFrame",
                "navfuse.Status"
            ]
        );
        for c in ch {
            assert_eq!(c["encoding"], "json");
            assert_eq!(c["schemaEncoding"], "jsonschema");
            // The schema is a JSON schema, as a string.
            let s: serde_json::Value =
                serde_json::from_str(c["schema"].as_str().expect("string")).expect("schema");
            assert_eq!(s["type"], "object");
        }
    }

    #[test]
    fn subscriptions_follow_subscribe_and_unsubscribe() {
        let ch = [1, 2, 3, 4];
        let mut s = Subscriptions::default();
        let r = s.apply(
            r#"{"op":"subscribe","subscriptions":[{"id":10,"channelId":1},{"id":11,"channelId":4},{"id":12,"channelId":9}]}"#,
            &ch,
        );
        assert_eq!((s.get(1), s.get(4), s.get(2)), (Some(10), Some(11), None));
        assert_eq!(r.len(), 1, "{r:?}");
        assert!(r[0].contains("no channel 9"), "{r:?}");
        // An id in use, and a channel subscribed twice, are refused with a warning.
        let r = s.apply(
            r#"{"op":"subscribe","subscriptions":[{"id":10,"channelId":2},{"id":13,"channelId":1}]}"#,
            &ch,
        );
        assert_eq!(r.len(), 2, "{r:?}");
        assert_eq!((s.get(1), s.get(2)), (Some(10), None));
        s.apply(r#"{"op":"unsubscribe","subscriptionIds":[10]}"#, &ch);
        assert_eq!((s.get(1), s.get(4)), (None, Some(11)));
        // Not understood: a status back, nothing changed.
        for bad in ["{", r#"{"x":1}"#, r#"{"op":"getParameters"}"#, "[]"] {
            let r = s.apply(bad, &ch);
            assert_eq!(r.len(), 1, "{bad}: {r:?}");
            let v: serde_json::Value = serde_json::from_str(&r[0]).expect("status json");
            assert_eq!(v["op"], "status", "{bad}");
        }
        assert_eq!(s.get(4), Some(11));
    }

    use nalgebra::{UnitQuaternion, Vector3};
    use navfuse_core::strapdown::NavState;
    use navfuse_core::units::DEG;
    use navfuse_filter::Status;
    use tungstenite::client::ClientRequestBuilder;

    /// A row at `t_s` moving north along a meridian.
    fn row(t_s: f64) -> SolutionRow {
        let z = Vector3::zeros();
        SolutionRow {
            t_s,
            nav: NavState {
                lat_rad: (45.0 + 1e-5 * t_s) * DEG,
                lon_rad: 7.5 * DEG,
                height_m: 300.0 + t_s,
                v_n: Vector3::new(1.1, 0.0, 0.0),
                q_nb: UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
            },
            accel_bias: z,
            gyro_bias: z,
            gyro_scale: z,
            accel_scale: z,
            pos_std_m: Vector3::new(0.5, 0.6, 1.2),
            vel_std_mps: z,
            att_std_rad: z,
            accel_bias_std: z,
            gyro_bias_std: z,
            rate_b_radps: z,
            cal: Default::default(),
            cal_std: Default::default(),
            gnss_pos_test_ratio: 0.25,
            gnss_vel_test_ratio: f64::NAN,
            status: Status::Nominal,
        }
    }

    fn sink(max_clients: usize, rate_hz: f64) -> FoxgloveSink {
        FoxgloveSink::open(&FoxgloveSinkConfig {
            listen: "127.0.0.1:0".into(),
            rate_hz,
            max_clients,
        })
        .expect("sink on loopback")
    }

    type Client = WebSocket<TcpStream>;

    /// A client offering the Foxglove subprotocol (or `protocol`), with a read timeout.
    fn connect(addr: SocketAddr, protocol: Option<&str>) -> Result<Client, String> {
        let stream = TcpStream::connect(addr).map_err(|e| e.to_string())?;
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .map_err(|e| e.to_string())?;
        let uri: tungstenite::http::Uri = format!("ws://{addr}/").parse().expect("uri");
        let mut req = ClientRequestBuilder::new(uri);
        if let Some(p) = protocol {
            req = req.with_sub_protocol(p);
        }
        tungstenite::client::client(req, stream)
            .map(|(ws, _)| ws)
            .map_err(|e| e.to_string())
    }

    fn text(ws: &mut Client) -> serde_json::Value {
        match ws.read().expect("a message") {
            Message::Text(t) => serde_json::from_str(t.as_str()).expect("json"),
            m => panic!("expected text, got {m:?}"),
        }
    }

    /// Hello, subscribe to every advertised channel (subscription id = 100 + channel id).
    fn subscribe_all(ws: &mut Client) -> Vec<(u32, String)> {
        assert_eq!(text(ws)["op"], "serverInfo");
        let adv = text(ws);
        assert_eq!(adv["op"], "advertise");
        let channels: Vec<(u32, String)> = adv["channels"]
            .as_array()
            .expect("channels")
            .iter()
            .map(|c| {
                (
                    c["id"].as_u64().expect("id") as u32,
                    c["schemaName"].as_str().expect("name").to_string(),
                )
            })
            .collect();
        let subs: Vec<serde_json::Value> = channels
            .iter()
            .map(|(id, _)| serde_json::json!({"id": 100 + id, "channelId": id}))
            .collect();
        ws.send(Message::text(
            serde_json::json!({"op": "subscribe", "subscriptions": subs}).to_string(),
        ))
        .expect("subscribe");
        channels
    }

    #[test]
    fn a_client_subscribes_and_decodes_every_row() {
        let mut s = sink(2, 10.0);
        let mut ws = connect(s.local_addr(), Some(SUBPROTOCOL)).expect("connect");
        let channels = subscribe_all(&mut ws);
        // Rows until the subscription shows (the client's thread takes it in on its own
        // time), then 3 s more; at 100 Hz of rows the 10 Hz sink sends every tenth.
        let (mut t, mut first_t) = (0.0, None);
        let mut got: Vec<(u32, u64, serde_json::Value)> = Vec::new();
        ws.get_ref()
            .set_read_timeout(Some(Duration::from_millis(2)))
            .expect("timeout");
        let end = Instant::now() + Duration::from_secs(20);
        while first_t.is_none_or(|t0| t < t0 + 3.0) {
            assert!(Instant::now() < end, "no message data within 20 s");
            s.row(&row(t));
            t += 0.01;
            loop {
                match ws.read() {
                    Ok(Message::Binary(b)) => {
                        assert_eq!(b[0], 0x01, "message data opcode");
                        let sub = u32::from_le_bytes(b[1..5].try_into().expect("4"));
                        let t_ns = u64::from_le_bytes(b[5..13].try_into().expect("8"));
                        let v: serde_json::Value =
                            serde_json::from_slice(&b[13..]).expect("JSON payload");
                        first_t.get_or_insert(t_ns as f64 * 1e-9);
                        got.push((sub, t_ns, v));
                    }
                    Ok(m) => panic!("unexpected {m:?}"),
                    Err(e) if would_block(&e) => break,
                    Err(e) => panic!("{e}"),
                }
            }
        }
        let stats = s.close();
        // What is left arrives before the close frame.
        loop {
            match ws.read() {
                Ok(Message::Binary(b)) => {
                    let sub = u32::from_le_bytes(b[1..5].try_into().expect("4"));
                    let t_ns = u64::from_le_bytes(b[5..13].try_into().expect("8"));
                    got.push((sub, t_ns, serde_json::from_slice(&b[13..]).expect("JSON")));
                }
                Ok(Message::Close(_)) => {}
                Ok(m) => panic!("unexpected {m:?}"),
                Err(tungstenite::Error::ConnectionClosed) => break,
                Err(e) if would_block(&e) => {}
                Err(e) => panic!("{e}"),
            }
        }
        assert_eq!(stats.clients, 1);
        assert_eq!((stats.dropped, stats.refused, stats.stalled), (0, 0, 0));
        assert_eq!(stats.sent, got.len() as u64);
        assert_eq!(stats.connected, 0, "the client's thread ended");
        // Each row on the four channels, in order, with the row's numbers.
        assert!(got.len() >= 4 * 25, "{} messages", got.len());
        assert_eq!(got.len() % 4, 0);
        for m in got.chunks(4) {
            let t_ns = m[0].1;
            let t_s = t_ns as f64 * 1e-9;
            for (k, (sub, t, v)) in m.iter().enumerate() {
                assert_eq!(*sub, 100 + channels[k].0, "{}", channels[k].1);
                assert_eq!(*t, t_ns);
                assert_eq!(v["timestamp"]["sec"].as_u64(), Some(t_s.floor() as u64));
            }
            let r = row(t_s);
            let fix = &m[0].2;
            let lat = fix["latitude"].as_f64().expect("latitude");
            assert!((lat - r.nav.lat_rad / DEG).abs() < 1e-9, "{lat}");
            let lon = fix["longitude"].as_f64().expect("longitude");
            assert!((lon - 7.5).abs() < 1e-12, "{lon}");
            let cov = fix["position_covariance"].as_array().expect("cov");
            // ENU: east variance first.
            assert!((cov[0].as_f64().expect("e") - 0.36).abs() < 1e-12);
            let tf = &m[1].2;
            assert_eq!(tf["parent_frame_id"], "map");
            assert!(tf["translation"]["y"].as_f64().expect("north") >= 0.0);
            assert_eq!(m[3].2["status"], "nominal");
            assert_eq!(m[3].2["gnss_pos_test_ratio"].as_f64(), Some(0.25));
        }
        // Times on the 10 Hz grid of solution time.
        let times: Vec<f64> = got.iter().step_by(4).map(|m| m.1 as f64 * 1e-9).collect();
        for w in times.windows(2) {
            assert!((w[1] - w[0] - 0.1).abs() < 0.011, "{w:?}");
        }
    }

    #[test]
    fn a_client_that_reads_nothing_costs_drops_not_time() {
        let mut s = sink(2, 1e6);
        let mut ws = connect(s.local_addr(), Some(SUBPROTOCOL)).expect("connect");
        subscribe_all(&mut ws);
        // Wait until the subscription is live: one message arrives.
        ws.get_ref()
            .set_read_timeout(Some(Duration::from_millis(20)))
            .expect("timeout");
        let mut t = 0.0;
        let end = Instant::now() + Duration::from_secs(20);
        loop {
            assert!(Instant::now() < end, "no message data within 20 s");
            s.row(&row(t));
            t += 0.01;
            match ws.read() {
                Ok(Message::Binary(_)) => break,
                Ok(_) => {}
                Err(e) if would_block(&e) => {}
                Err(e) => panic!("{e}"),
            }
        }
        let before = s.stats();
        // Now the client stops reading: the socket and then the queue fill; every later row
        // is still taken at once, its messages queued or dropped and counted.
        let rows = 30_000u64;
        for _ in 0..rows {
            s.row(&row(t));
            t += 0.01;
        }
        let during = s.stats();
        assert_eq!(during.rows - before.rows, rows);
        assert!(during.dropped > 0, "{during:?}");
        let stats = s.close();
        let offered = 4 * stats.rows;
        assert!(
            stats.sent + stats.dropped <= offered && stats.sent + stats.dropped >= 4 * rows,
            "{stats:?}"
        );
        println!("a client that reads nothing: {}", stats.describe());
        drop(ws);
    }

    /// A client that vanishes (its socket closed without a close frame) ends its thread; the
    /// rows go on being taken, and a new client is served in its place.
    #[test]
    fn a_vanished_client_ends_its_thread_and_the_sink_goes_on() {
        let mut s = sink(1, 1e6);
        let mut ws = connect(s.local_addr(), Some(SUBPROTOCOL)).expect("connect");
        subscribe_all(&mut ws);
        let mut t = 0.0;
        let mut step = |s: &mut FoxgloveSink| {
            s.row(&row(t));
            t += 0.01;
        };
        let end = Instant::now() + Duration::from_secs(20);
        ws.get_ref()
            .set_read_timeout(Some(Duration::from_millis(2)))
            .expect("timeout");
        loop {
            assert!(Instant::now() < end, "no message data within 20 s");
            step(&mut s);
            if matches!(ws.read(), Ok(Message::Binary(_))) {
                break;
            }
        }
        drop(ws);
        while s.stats().connected > 0 {
            assert!(Instant::now() < end, "the client's thread did not end");
            step(&mut s);
            std::thread::sleep(Duration::from_millis(1));
        }
        // Its place is free again (max_clients = 1).
        let mut again = connect(s.local_addr(), Some(SUBPROTOCOL)).expect("a new client");
        assert_eq!(text(&mut again)["op"], "serverInfo");
        step(&mut s);
        let stats = s.close();
        assert_eq!(
            (stats.clients, stats.refused, stats.stalled),
            (2, 0, 0),
            "{stats:?}"
        );
    }

    #[test]
    fn clients_without_the_subprotocol_or_over_the_limit_are_refused() {
        let s = sink(1, 10.0);
        let e = connect(s.local_addr(), None).expect_err("no subprotocol");
        assert!(e.contains("400"), "{e}");
        let e = connect(s.local_addr(), Some("other.v1")).expect_err("other subprotocol");
        assert!(e.contains("400"), "{e}");
        let mut first = connect(s.local_addr(), Some(SUBPROTOCOL)).expect("first client");
        assert_eq!(text(&mut first)["op"], "serverInfo");
        assert!(
            connect(s.local_addr(), Some(SUBPROTOCOL)).is_err(),
            "second client"
        );
        let stats = s.close();
        assert_eq!((stats.clients, stats.refused), (1, 3), "{stats:?}");
    }

    /// `[sinks.foxglove]` in a live file: an empty table is the loopback default; a wrong
    /// key or address names the key.
    #[test]
    fn live_files_with_the_foxglove_table() {
        let base = "[sources.imu_serial]\nport = \"/dev/a\"\nbaud = 1\n[sinks]\ncsv = \"x.csv\"\n\
                    [sinks.foxglove]\n";
        let c = crate::LiveConfig::parse(base, "t").expect("valid");
        assert_eq!(c.sinks.foxglove, Some(FoxgloveSinkConfig::default()));
        assert!(c.describe().contains("sink foxglove: WebSocket (foxglove.websocket.v1) on ws://127.0.0.1:8765 (loopback only)"));
        for (keys, expect) in [
            (
                "listen = \"8765\"",
                "sinks.foxglove.listen = \"8765\": expected IP:PORT",
            ),
            (
                "rate_hz = -1.0",
                "sinks.foxglove.rate_hz must be a positive",
            ),
            ("port = 8765", "unknown field `port`"),
        ] {
            let e = crate::LiveConfig::parse(&format!("{base}{keys}\n"), "t")
                .expect_err(keys)
                .to_string();
            assert!(e.contains(expect), "{keys}: {e}");
        }
    }

    #[test]
    fn config_defaults_to_loopback_and_checks_keys() {
        let c = FoxgloveSinkConfig::default();
        assert_eq!(c.address().ok().map(|a| a.ip().is_loopback()), Some(true));
        assert!(c.check().is_ok());
        assert!(c.describe().contains("loopback only"));
        let open = FoxgloveSinkConfig {
            listen: "0.0.0.0:8765".into(),
            ..c.clone()
        };
        assert!(open.check().is_ok());
        assert!(open.describe().contains("reachable from the network"));
        for (bad, key) in [
            (
                FoxgloveSinkConfig {
                    listen: "localhost".into(),
                    ..c.clone()
                },
                "sinks.foxglove.listen",
            ),
            (
                FoxgloveSinkConfig {
                    rate_hz: 0.0,
                    ..c.clone()
                },
                "sinks.foxglove.rate_hz",
            ),
            (
                FoxgloveSinkConfig {
                    max_clients: 0,
                    ..c.clone()
                },
                "sinks.foxglove.max_clients",
            ),
        ] {
            let e = bad.check().expect_err(key);
            assert_eq!(e.key(), Some(key), "{e}");
            assert!(e.to_string().contains(key), "{e}");
        }
    }
}
