//! [`ArduinoRobot`]: the real robot behind [`smarod_hal::Hardware`].
//!
//! The link is served by the host even while the caller does something else: a keep-alive
//! thread owned by the robot sends a HEARTBEAT whenever no SET_DUTIES or HEARTBEAT went out
//! for [`ArduinoConfig::heartbeat_interval`] and keeps reading the line, so an operator
//! prompt, a file or a Python caller between two calls does not trip the firmware's command
//! watchdog, and the telemetry stays fresh. The thread is part of the host process: a host
//! that is really gone (killed, hung, stopped with SIGSTOP) stops feeding the watchdog and the
//! firmware switches every output off after its `watchdog_ms`. The thread never clears a trip
//! (a HEARTBEAT does not; only the caller's next SET_DUTIES does), and a trip it reads is
//! kept for the caller's next [`Hardware::read`].

use std::collections::VecDeque;
use std::io::{ErrorKind as IoErrorKind, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serialport::SerialPort;
use smarod_hal::{Hardware, Measurement, StatusFlags};

use crate::error::ArduinoError;
use crate::frame::{self, Event, FrameAccumulator, FrameError, MAX_PAYLOAD, MAX_WIRE};
use crate::message::{
    Calibration, CalibrationReply, DUTY_FULL, FirmwareConfig, HelloReply, PROTOCOL_VERSION,
    Request, Response, Stats, Telemetry, feature,
};

/// How the host talks to the firmware.
#[derive(Debug, Clone, PartialEq)]
pub struct ArduinoConfig {
    /// Baud rate (the firmware runs at 115 200).
    pub baud: u32,
    /// How long a request waits for its ACK or reply.
    pub response_timeout: Duration,
    /// How old the latest telemetry may be before [`Hardware::read`] waits for a new one, and
    /// how long it then waits.
    pub telemetry_timeout: Duration,
    /// A heartbeat goes out when no SET_DUTIES or HEARTBEAT was sent for this long (from
    /// [`Hardware::wait_until`] and from the keep-alive thread), so that the firmware's
    /// command watchdog only trips when the host is really gone. Must stay well below the
    /// firmware's `watchdog_ms` (250 ms by default).
    pub heartbeat_interval: Duration,
    /// Serve the link from a background thread while the caller is not talking to the robot
    /// (see the module's documentation). Off: heartbeats go out only inside
    /// [`Hardware::wait_until`] (tests of the firmware's watchdog use it to play a silent
    /// host).
    pub keep_alive: bool,
    /// Reopen the port once per call after it went away.
    pub reconnect: bool,
    /// How long [`ArduinoRobot::open`] keeps saying hello: opening the port resets an Uno
    /// (DTR), and its bootloader takes about a second before the firmware answers.
    pub boot_timeout: Duration,
    /// Safety limits sent to the firmware at open (its defaults when `None`).
    pub firmware: Option<FirmwareConfig>,
}

impl Default for ArduinoConfig {
    fn default() -> Self {
        Self {
            baud: 115_200,
            response_timeout: Duration::from_millis(300),
            telemetry_timeout: Duration::from_millis(300),
            heartbeat_interval: Duration::from_millis(80),
            keep_alive: true,
            reconnect: true,
            boot_timeout: Duration::from_secs(3),
            firmware: None,
        }
    }
}

/// Host-side counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// Valid frames received.
    pub frames: u64,
    /// Telemetry frames received.
    pub telemetry: u64,
    /// Telemetry frames missing (gaps in their sequence numbers).
    pub telemetry_lost: u64,
    /// Received frames with a bad CRC.
    pub crc_errors: u64,
    /// Received frames with bad COBS, too short or too long.
    pub framing_errors: u64,
    /// Received frames that did not parse as a message.
    pub message_errors: u64,
    /// NACKs received.
    pub nacks: u64,
    /// Requests that timed out.
    pub timeouts: u64,
    /// Times the port was reopened.
    pub reconnects: u64,
    /// Heartbeats the keep-alive thread sent (the caller was busy elsewhere).
    pub keep_alive_heartbeats: u64,
    /// Watchdog trips seen in the telemetry (frames whose WATCHDOG_TRIPPED rose).
    pub watchdog_trips: u64,
}

/// Requests that feed (and arm) the firmware's command watchdog.
fn arms_watchdog(req: &Request) -> bool {
    matches!(
        req,
        Request::SetDuties(_) | Request::Heartbeat | Request::SetPump(_)
    )
}

fn lock(link: &Mutex<Link>) -> MutexGuard<'_, Link> {
    link.lock().unwrap_or_else(|e| e.into_inner())
}

/// How long one read of the port blocks at most.
const PORT_TIMEOUT: Duration = Duration::from_millis(10);

fn open_port(path: &str, baud: u32) -> Result<Box<dyn SerialPort>, ArduinoError> {
    serialport::new(path, baud)
        .timeout(PORT_TIMEOUT)
        .open()
        .map_err(|source| ArduinoError::Open {
            path: path.to_string(),
            source,
        })
}

/// The line and what the host knows of it, shared by the caller and the keep-alive thread.
struct Link {
    path: String,
    baud: u32,
    reconnect: bool,
    port: Option<Box<dyn SerialPort>>,
    acc: FrameAccumulator,
    seq: u8,
    start: Instant,
    latest: Option<(Telemetry, Instant)>,
    last_telemetry_seq: Option<u8>,
    // Firmware clock unwrapped and anchored to the host clock.
    fw_anchor: Option<(u32, f64)>,
    fw_last_us: u32,
    fw_elapsed_us: u64,
    // Last SET_DUTIES or HEARTBEAT written (what feeds the firmware's watchdog).
    last_fed: Instant,
    // The host sent something that arms the firmware's watchdog since the port opened or
    // the firmware rebooted: before that the keep-alive thread stays quiet, as the host does.
    armed: bool,
    counters: Counters,
    // Answers received and not yet taken (several can arrive in one read).
    answers: VecDeque<(u8, Response)>,
    // Sequence numbers of the keep-alive thread's heartbeats still unanswered: their ACKs
    // are nobody's answer and are dropped.
    keep_alive_seqs: VecDeque<u8>,
    // The last telemetry frame carried WATCHDOG_TRIPPED.
    tripped: bool,
    // A trip was seen that no `read` has returned yet.
    trip_pending: bool,
    // The fan duty last acknowledged, while the firmware still holds it: a SET_FAN of the
    // same duty is not sent again (the loop sets the fan every cycle, mostly to 0). Forgotten
    // at a trip (the firmware forgets the fan then) and when the port goes away.
    fan_sent: Option<u16>,
}

impl Link {
    fn next_seq(&mut self) -> u8 {
        // 0 is left to the firmware's frame-error NACKs.
        self.seq = if self.seq == 255 { 1 } else { self.seq + 1 };
        self.seq
    }

    fn port(&mut self) -> Result<&mut Box<dyn SerialPort>, ArduinoError> {
        if self.port.is_none() {
            if !self.reconnect {
                return Err(ArduinoError::Io {
                    path: self.path.clone(),
                    source: std::io::Error::new(IoErrorKind::NotConnected, "port closed"),
                });
            }
            let p = open_port(&self.path, self.baud)?;
            self.acc.reset();
            self.counters.reconnects += 1;
            // Opening the port resets an Uno: its watchdog waits for the first command.
            self.armed = false;
            self.fan_sent = None;
            self.port = Some(p);
        }
        match self.port.as_mut() {
            Some(p) => Ok(p),
            None => Err(ArduinoError::Io {
                path: self.path.clone(),
                source: std::io::Error::new(IoErrorKind::NotConnected, "port closed"),
            }),
        }
    }

    fn write_raw(&mut self, bytes: &[u8]) -> Result<(), ArduinoError> {
        let path = self.path.clone();
        let port = self.port()?;
        let res = port.write_all(bytes).and_then(|_| port.flush());
        match res {
            Ok(()) => Ok(()),
            Err(source) => {
                self.port = None;
                self.fan_sent = None;
                Err(ArduinoError::Io { path, source })
            }
        }
    }

    /// Encodes and writes `req` under `seq`.
    fn send(&mut self, req: Request, seq: u8) -> Result<(), ArduinoError> {
        let mut payload = [0u8; MAX_PAYLOAD];
        let n = req.encode(seq, &mut payload);
        let mut wire = [0u8; MAX_WIRE];
        let Some(w) = frame::encode(&payload[..n], &mut wire) else {
            return Err(ArduinoError::Unexpected {
                request: req.msg_type(),
                msg_type: 0,
            });
        };
        self.write_raw(&wire[..w])?;
        if arms_watchdog(&req) {
            self.armed = true;
        }
        if matches!(req, Request::SetDuties(_) | Request::Heartbeat) {
            self.last_fed = Instant::now();
        }
        Ok(())
    }

    /// Reads for at most `timeout`; returns at the first non-telemetry message (telemetry is
    /// kept as the latest measurement).
    fn poll(&mut self, timeout: Duration) -> Result<Option<(u8, Response)>, ArduinoError> {
        if let Some(a) = self.answers.pop_front() {
            return Ok(Some(a));
        }
        let deadline = Instant::now() + timeout;
        let mut buf = [0u8; 64];
        loop {
            let path = self.path.clone();
            let port = self.port()?;
            let n = match port.read(&mut buf) {
                Ok(n) => n,
                Err(e)
                    if e.kind() == IoErrorKind::TimedOut
                        || e.kind() == IoErrorKind::WouldBlock
                        || e.kind() == IoErrorKind::Interrupted =>
                {
                    0
                }
                Err(source) => {
                    self.port = None;
                    self.fan_sent = None;
                    self.fan_sent = None;
                    return Err(ArduinoError::Io { path, source });
                }
            };
            self.take_bytes(&buf[..n]);
            if let Some(a) = self.answers.pop_front() {
                return Ok(Some(a));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
        }
    }

    /// Reads what is waiting on the line without blocking (the keep-alive thread's read).
    fn drain(&mut self) {
        let mut buf = [0u8; 64];
        let Some(port) = self.port.as_mut() else {
            return;
        };
        // A zero timeout for this read only: it returns at once when nothing waits.
        if port.set_timeout(Duration::ZERO).is_err() {
            return;
        }
        let mut got = Vec::new();
        for _ in 0..1024 {
            match port.read(&mut buf) {
                Ok(0) | Err(_) => break, // errors: the caller's next read reports them
                Ok(n) => got.extend_from_slice(&buf[..n]),
            }
        }
        let _ = port.set_timeout(PORT_TIMEOUT);
        self.take_bytes(&got);
    }

    fn take_bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            if let Some((seq, r)) = self.push_byte(b) {
                if let Some(i) = self.keep_alive_seqs.iter().position(|&s| s == seq) {
                    // The answer to a keep-alive heartbeat: nobody waits for it.
                    self.keep_alive_seqs.remove(i);
                    continue;
                }
                // Every other answer is kept, in order: a caller skips the ones that are not
                // its own (late answers to an earlier request).
                self.answers.push_back((seq, r));
            }
        }
    }

    /// The keep-alive thread's turn: read what waits, and feed the watchdog if it is due.
    fn serve(&mut self, interval: Duration) {
        if self.port.is_none() {
            return; // gone: the caller finds out (and reconnects if it may)
        }
        self.drain();
        if self.armed && self.last_fed.elapsed() >= interval {
            let seq = self.next_seq();
            if self.send(Request::Heartbeat, seq).is_ok() {
                self.counters.keep_alive_heartbeats += 1;
                if self.keep_alive_seqs.len() >= 16 {
                    self.keep_alive_seqs.pop_front();
                }
                self.keep_alive_seqs.push_back(seq);
            }
        }
    }

    fn push_byte(&mut self, b: u8) -> Option<(u8, Response)> {
        match self.acc.push(b) {
            Event::Consumed => None,
            Event::Error(FrameError::Crc) => {
                self.counters.crc_errors += 1;
                None
            }
            Event::Error(_) => {
                self.counters.framing_errors += 1;
                None
            }
            Event::Frame(_) => {
                self.counters.frames += 1;
                match Response::decode(self.acc.payload()) {
                    Ok((seq, Response::Telemetry(t))) => {
                        self.on_telemetry(seq, t);
                        None
                    }
                    Ok((seq, r)) => {
                        if matches!(r, Response::Nack { .. }) {
                            self.counters.nacks += 1;
                        }
                        Some((seq, r))
                    }
                    Err(_) => {
                        self.counters.message_errors += 1;
                        None
                    }
                }
            }
        }
    }

    fn on_telemetry(&mut self, seq: u8, t: Telemetry) {
        self.counters.telemetry += 1;
        if let Some(last) = self.last_telemetry_seq {
            let gap = seq.wrapping_sub(last);
            if gap > 1 && gap < 128 {
                self.counters.telemetry_lost += u64::from(gap - 1);
            }
        }
        self.last_telemetry_seq = Some(seq);
        let tripped = t.flags & StatusFlags::WATCHDOG_TRIPPED != 0;
        if tripped && !self.tripped {
            self.counters.watchdog_trips += 1;
            self.trip_pending = true;
        }
        self.tripped = tripped;
        if tripped {
            self.fan_sent = None;
        }
        let host_s = self.start.elapsed().as_secs_f64();
        match self.fw_anchor {
            None => {
                self.fw_anchor = Some((t.timestamp_us, host_s));
                self.fw_elapsed_us = 0;
            }
            Some(_) => {
                let d = t.timestamp_us.wrapping_sub(self.fw_last_us);
                if d > 10_000_000 {
                    // The firmware restarted (or a very long gap): anchor again.
                    self.fw_anchor = Some((t.timestamp_us, host_s));
                    self.fw_elapsed_us = 0;
                } else {
                    self.fw_elapsed_us += u64::from(d);
                }
            }
        }
        self.fw_last_us = t.timestamp_us;
        self.latest = Some((t, Instant::now()));
    }

    fn firmware_now_s(&self) -> Option<f64> {
        self.fw_anchor
            .map(|(_, host_s)| host_s + self.fw_elapsed_us as f64 * 1e-6)
    }

    fn measurement(&self, t: &Telemetry) -> Measurement {
        let anchor_s = self.fw_anchor.map_or(0.0, |(_, h)| h);
        let mut flags = (t.flags & 0x1F) | (u16::from(t.channel_faults & 0x07) << 12);
        if self.trip_pending {
            flags |= StatusFlags::WATCHDOG_TRIPPED;
        }
        Measurement {
            time_s: anchor_s + self.fw_elapsed_us as f64 * 1e-6,
            tensions_n: t.tension_un.map(|v| f64::from(v) * 1e-6),
            // The five flags the hal knows, and the firmware's channel mask in bits 12-14.
            status: StatusFlags(flags),
            tracked_tip_m: None,
        }
    }
}

/// The keep-alive thread and its stop flag.
struct KeepAlive {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<()>,
}

fn spawn_keep_alive(link: Arc<Mutex<Link>>, interval: Duration) -> std::io::Result<KeepAlive> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    // A few looks per interval: a heartbeat is at most one look late.
    let look = (interval / 8).clamp(Duration::from_millis(1), Duration::from_millis(10));
    let thread = std::thread::Builder::new()
        .name("smarod-keep-alive".into())
        .spawn(move || {
            while !flag.load(Ordering::SeqCst) {
                std::thread::sleep(look);
                lock(&link).serve(interval);
            }
        })?;
    Ok(KeepAlive { stop, thread })
}

/// The Arduino robot on a serial port.
///
/// ```no_run
/// use smarod_hal::Hardware;
/// use smarod_hal_arduino::{ArduinoConfig, ArduinoRobot};
///
/// let mut robot = ArduinoRobot::open("/dev/ttyACM0", ArduinoConfig::default())?;
/// println!("firmware {:?}", robot.identity().firmware_version);
/// robot.set_duties([0.2, 0.0, 0.0])?;
/// // The keep-alive thread feeds the firmware's watchdog while the host waits elsewhere.
/// std::thread::sleep(std::time::Duration::from_secs(2));
/// let m = robot.read()?;
/// println!("tensions {:?} N", m.tensions_n);
/// robot.outputs_off()?;
/// # Ok::<(), smarod_hal_arduino::ArduinoError>(())
/// ```
pub struct ArduinoRobot {
    path: String,
    config: ArduinoConfig,
    identity: HelloReply,
    link: Arc<Mutex<Link>>,
    keep_alive: Option<KeepAlive>,
}

impl core::fmt::Debug for ArduinoRobot {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ArduinoRobot")
            .field("path", &self.path)
            .field("identity", &self.identity)
            .field("counters", &self.counters())
            .field("keep_alive", &self.keep_alive.is_some())
            .finish_non_exhaustive()
    }
}

impl ArduinoRobot {
    /// Opens the port, says hello (checking the protocol version), sends the firmware
    /// configuration, if one is given, and starts the keep-alive thread (if configured).
    pub fn open(path: &str, config: ArduinoConfig) -> Result<Self, ArduinoError> {
        let port = open_port(path, config.baud)?;
        let now = Instant::now();
        let link = Link {
            path: path.to_string(),
            baud: config.baud,
            reconnect: config.reconnect,
            port: Some(port),
            acc: FrameAccumulator::new(),
            seq: 0,
            start: now,
            latest: None,
            last_telemetry_seq: None,
            fw_anchor: None,
            fw_last_us: 0,
            fw_elapsed_us: 0,
            last_fed: now,
            armed: false,
            counters: Counters::default(),
            answers: VecDeque::new(),
            keep_alive_seqs: VecDeque::new(),
            tripped: false,
            trip_pending: false,
            fan_sent: None,
        };
        let mut robot = Self {
            path: path.to_string(),
            config,
            identity: HelloReply {
                firmware_version: [0; 3],
                protocol_version: 0,
                channels: 0,
                telemetry_hz: 0,
                watchdog_ms: 0,
                duty_cap: 0,
                reset_cause: 0,
                calibration_stored: 0,
                features: 0,
            },
            link: Arc::new(Mutex::new(link)),
            keep_alive: None,
        };
        // A delimiter first: whatever half frame the line held is closed off.
        robot.write_raw(&[0])?;
        let boot_deadline = Instant::now() + robot.config.boot_timeout;
        loop {
            match robot.hello() {
                Ok(_) => break,
                Err(e @ ArduinoError::Timeout { .. }) => {
                    if Instant::now() >= boot_deadline {
                        return Err(e);
                    }
                    robot.write_raw(&[0])?;
                }
                Err(e) => return Err(e),
            }
        }
        if let Some(cfg) = robot.config.firmware {
            robot.set_config(cfg)?;
        }
        if robot.config.keep_alive {
            let k = spawn_keep_alive(robot.link.clone(), robot.config.heartbeat_interval).map_err(
                |source| ArduinoError::Io {
                    path: robot.path.clone(),
                    source,
                },
            )?;
            robot.keep_alive = Some(k);
        }
        Ok(robot)
    }

    fn link(&self) -> MutexGuard<'_, Link> {
        lock(&self.link)
    }

    /// The port's path.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// The firmware's identity from the last hello.
    pub fn identity(&self) -> HelloReply {
        self.identity
    }

    /// Host-side counters.
    pub fn counters(&self) -> Counters {
        self.link().counters
    }

    /// True while the keep-alive thread serves the link.
    pub fn keep_alive_running(&self) -> bool {
        self.keep_alive
            .as_ref()
            .is_some_and(|k| !k.thread.is_finished())
    }

    /// The latest telemetry frame, if any arrived.
    pub fn latest_telemetry(&self) -> Option<Telemetry> {
        self.link().latest.map(|(t, _)| t)
    }

    /// Asks the firmware for its identity.
    pub fn hello(&mut self) -> Result<HelloReply, ArduinoError> {
        match self.request(Request::Hello)? {
            Response::Hello(h) => {
                if h.protocol_version != PROTOCOL_VERSION {
                    return Err(ArduinoError::ProtocolVersion {
                        found: h.protocol_version,
                        expected: PROTOCOL_VERSION,
                    });
                }
                self.identity = h;
                Ok(h)
            }
            other => Err(self.unexpected(Request::Hello, &other)),
        }
    }

    /// Sets the firmware's safety limits.
    pub fn set_config(&mut self, config: FirmwareConfig) -> Result<(), ArduinoError> {
        self.request_ack(Request::SetConfig(config))
    }

    /// Sets and stores one cell's calibration; returns once it is in EEPROM.
    pub fn set_calibration(
        &mut self,
        channel: u8,
        calibration: Calibration,
    ) -> Result<(), ArduinoError> {
        self.request_ack(Request::SetCalibration {
            channel,
            calibration,
        })
    }

    /// One cell's calibration as the firmware holds it.
    pub fn calibration(&mut self, channel: u8) -> Result<CalibrationReply, ArduinoError> {
        let req = Request::GetCalibration { channel };
        match self.request(req)? {
            Response::Calibration(c) => Ok(c),
            other => Err(self.unexpected(req, &other)),
        }
    }

    /// The firmware's counters.
    pub fn firmware_stats(&mut self) -> Result<Stats, ArduinoError> {
        match self.request(Request::GetStats)? {
            Response::Stats(s) => Ok(s),
            other => Err(self.unexpected(Request::GetStats, &other)),
        }
    }

    /// Feeds the command watchdog and waits for the ACK.
    pub fn heartbeat(&mut self) -> Result<(), ArduinoError> {
        self.request_ack(Request::Heartbeat)
    }

    /// Resets the MCU (through its hardware watchdog), waits for it to come back and says hello.
    pub fn reboot(&mut self) -> Result<HelloReply, ArduinoError> {
        self.request_ack(Request::Reboot)?;
        let deadline = Instant::now() + Duration::from_secs(3);
        {
            let mut l = self.link();
            l.latest = None;
            l.last_telemetry_seq = None;
            // The rebooted firmware's watchdog waits for the first command again.
            l.armed = false;
            l.fan_sent = None;
        }
        loop {
            std::thread::sleep(Duration::from_millis(100));
            match self.hello() {
                Ok(h) => return Ok(h),
                Err(e) if Instant::now() >= deadline => return Err(e),
                Err(_) => {}
            }
        }
    }

    /// Sends any request and returns the firmware's answer (an ACK, a reply); a NACK becomes
    /// [`ArduinoError::Nack`].
    pub fn request(&mut self, req: Request) -> Result<Response, ArduinoError> {
        let seq = {
            let mut l = self.link();
            let seq = l.next_seq();
            l.send(req, seq)?;
            seq
        };
        let deadline = Instant::now() + self.config.response_timeout;
        loop {
            let remaining = deadline.saturating_duration_since(Instant::now());
            if remaining.is_zero() {
                self.link().counters.timeouts += 1;
                return Err(ArduinoError::Timeout {
                    what: "answer",
                    timeout_ms: self.config.response_timeout.as_millis() as u64,
                });
            }
            // Short slices: the keep-alive thread gets the line between them.
            let got = self.link().poll(remaining.min(Duration::from_millis(10)))?;
            if let Some((rseq, resp)) = got {
                if rseq != seq {
                    continue; // a late answer to an earlier request, or a frame-error NACK
                }
                if let Response::Nack { ref_type, code } = resp {
                    if ref_type == req.msg_type() {
                        return Err(ArduinoError::Nack {
                            msg_type: ref_type,
                            code,
                        });
                    }
                    continue;
                }
                return Ok(resp);
            }
        }
    }

    /// Writes raw bytes to the line (tests use it to send garbage).
    pub fn write_raw(&mut self, bytes: &[u8]) -> Result<(), ArduinoError> {
        self.link().write_raw(bytes)
    }

    fn request_ack(&mut self, req: Request) -> Result<(), ArduinoError> {
        match self.request(req)? {
            Response::Ack { ref_type } if ref_type == req.msg_type() => Ok(()),
            other => Err(self.unexpected(req, &other)),
        }
    }

    fn unexpected(&self, req: Request, resp: &Response) -> ArduinoError {
        ArduinoError::Unexpected {
            request: req.msg_type(),
            msg_type: resp.msg_type(),
        }
    }

    /// The next answer (anything but telemetry) with its sequence number, waiting at most
    /// `timeout`; `None` if none came. For hosts that keep several requests in flight.
    pub fn next_answer(
        &mut self,
        timeout: Duration,
    ) -> Result<Option<(u8, Response)>, ArduinoError> {
        let deadline = Instant::now() + timeout;
        loop {
            let remaining = deadline.saturating_duration_since(Instant::now());
            let got = self.link().poll(remaining.min(Duration::from_millis(10)))?;
            if got.is_some() || remaining.is_zero() {
                return Ok(got);
            }
        }
    }

    /// Waits for a telemetry frame newer than the current latest; returns it.
    pub fn next_telemetry(&mut self, timeout: Duration) -> Result<Telemetry, ArduinoError> {
        let before = self.link().counters.telemetry;
        let deadline = Instant::now() + timeout;
        loop {
            {
                let mut l = self.link();
                if l.counters.telemetry != before {
                    if let Some((t, _)) = l.latest {
                        return Ok(t);
                    }
                }
                let remaining = deadline.saturating_duration_since(Instant::now());
                if remaining.is_zero() {
                    l.counters.timeouts += 1;
                    return Err(ArduinoError::Timeout {
                        what: "telemetry",
                        timeout_ms: timeout.as_millis() as u64,
                    });
                }
                l.poll(remaining.min(Duration::from_millis(10)))?;
            }
        }
    }

    fn duty_units(duties: [f64; 3]) -> Result<[u16; 3], ArduinoError> {
        let mut out = [0u16; 3];
        for (o, &d) in out.iter_mut().zip(duties.iter()) {
            if !(0.0..=1.0).contains(&d) {
                return Err(ArduinoError::OutOfRange {
                    what: "duty",
                    value: d,
                    limit: "[0, 1]",
                });
            }
            *o = (d * f64::from(DUTY_FULL)).round() as u16;
        }
        Ok(out)
    }
}

impl Drop for ArduinoRobot {
    /// Switches every output off (zero duties, pump off) before the port closes, so a host
    /// that stops, returns early or panics never leaves the springs heating until the
    /// firmware's watchdog; then stops the keep-alive thread. Best effort and short: no
    /// reconnect, at most 200 ms per request.
    fn drop(&mut self) {
        let connected = {
            let mut l = self.link();
            l.reconnect = false;
            l.port.is_some()
        };
        if connected {
            self.config.reconnect = false;
            self.config.response_timeout =
                self.config.response_timeout.min(Duration::from_millis(200));
            let _ = self.set_duties([0.0; 3]);
            let _ = self.set_pump(false);
            if self.has_fan() {
                let _ = self.set_fan(0.0);
            }
        }
        if let Some(k) = self.keep_alive.take() {
            k.stop.store(true, Ordering::SeqCst);
            let _ = k.thread.join();
        }
    }
}

impl Hardware for ArduinoRobot {
    type Error = ArduinoError;

    /// The latest telemetry as a measurement (waiting for a new frame when it is older than
    /// `telemetry_timeout`). A watchdog trip seen in any telemetry frame since the last `read`
    /// is in its status (WATCHDOG_TRIPPED), even when the firmware cleared it since (the next
    /// SET_DUTIES does): every trip reaches the caller once.
    fn read(&mut self) -> Result<Measurement, ArduinoError> {
        {
            // Everything that waits on the line first: after a pause of the caller without
            // the keep-alive, the newest frame is the last one waiting, not the first.
            let mut l = self.link();
            l.poll(Duration::ZERO)?;
            l.drain();
        }
        let fresh = self
            .link()
            .latest
            .is_some_and(|(_, at)| at.elapsed() <= self.config.telemetry_timeout);
        if !fresh {
            self.next_telemetry(self.config.telemetry_timeout)?;
        }
        let mut l = self.link();
        match l.latest {
            Some((t, _)) => {
                let m = l.measurement(&t);
                l.trip_pending = false;
                Ok(m)
            }
            None => Err(ArduinoError::Timeout {
                what: "telemetry",
                timeout_ms: self.config.telemetry_timeout.as_millis() as u64,
            }),
        }
    }

    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), ArduinoError> {
        let d = Self::duty_units(duties)?;
        self.request_ack(Request::SetDuties(d))
    }

    fn set_pump(&mut self, on: bool) -> Result<(), ArduinoError> {
        self.request_ack(Request::SetPump(on))
    }

    fn tare(&mut self) -> Result<(), ArduinoError> {
        self.request_ack(Request::Tare { mask: 0b111 })
    }

    /// A firmware whose hello says it drives a fan (firmware 0.2 on: the fan on A1).
    fn has_fan(&self) -> bool {
        self.identity.features & feature::FAN != 0
    }

    /// SET_FAN. Without a fan only 0 is accepted (and nothing is sent).
    fn set_fan(&mut self, duty: f64) -> Result<(), ArduinoError> {
        if !self.has_fan() {
            if duty == 0.0 {
                return Ok(());
            }
            return Err(ArduinoError::OutOfRange {
                what: "fan duty (the firmware reports no fan)",
                value: duty,
                limit: "0",
            });
        }
        if !(0.0..=1.0).contains(&duty) {
            return Err(ArduinoError::OutOfRange {
                what: "fan duty",
                value: duty,
                limit: "[0, 1]",
            });
        }
        let units = (duty * f64::from(DUTY_FULL)).round() as u16;
        if self.link().fan_sent == Some(units) {
            return Ok(());
        }
        self.request_ack(Request::SetFan(units))?;
        self.link().fan_sent = Some(units);
        Ok(())
    }

    /// The robot's clock: the firmware's (telemetry timestamps, unwrapped), anchored to the
    /// host's clock at the first telemetry frame; the host's clock until then. Pacing on the
    /// firmware's clock keeps control, measurement and the robot on one time base, also in
    /// the twin when the emulator runs slower than real time.
    fn now_s(&self) -> f64 {
        let l = self.link();
        l.firmware_now_s()
            .unwrap_or_else(|| l.start.elapsed().as_secs_f64())
    }

    /// Returns once the firmware's clock is within half a telemetry period of `time_s` (the
    /// telemetry frame that marks it has arrived), sending heartbeats meanwhile. No telemetry
    /// for `telemetry_timeout` is a timeout error.
    fn wait_until(&mut self, time_s: f64) -> Result<(), ArduinoError> {
        let hz = if self.identity.telemetry_hz > 0 {
            f64::from(self.identity.telemetry_hz)
        } else {
            50.0
        };
        let interval = self.config.heartbeat_interval;
        loop {
            let (reached, due, before) = {
                let l = self.link();
                let reached = match l.firmware_now_s() {
                    Some(now) => now + 0.5 / hz >= time_s,
                    None => l.start.elapsed().as_secs_f64() >= time_s,
                };
                (
                    reached,
                    l.last_fed.elapsed() >= interval,
                    l.counters.telemetry,
                )
            };
            if reached {
                return Ok(());
            }
            if due {
                self.heartbeat()?;
                continue;
            }
            let deadline = Instant::now() + self.config.telemetry_timeout;
            loop {
                let mut l = self.link();
                if l.counters.telemetry != before || l.last_fed.elapsed() >= interval {
                    break;
                }
                if Instant::now() >= deadline {
                    l.counters.timeouts += 1;
                    return Err(ArduinoError::Timeout {
                        what: "telemetry",
                        timeout_ms: self.config.telemetry_timeout.as_millis() as u64,
                    });
                }
                let until_beat = interval.saturating_sub(l.last_fed.elapsed());
                l.poll(until_beat.clamp(Duration::from_millis(1), Duration::from_millis(10)))?;
            }
        }
    }
}
