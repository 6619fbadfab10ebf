//! Both names of the Foxglove WebSocket protocol on one port.
//!
//! The Foxglove SDK's server (0.25) accepts a client only when it asks for the subprotocol
//! `foxglove.sdk.v1`; older Foxglove Studio releases, Lichtblick and the protocol's own
//! specification (foxglove/ws-protocol) ask for `foxglove.websocket.v1`, the same protocol under
//! its first name (Foxglove's stated position: the two are identical for now). A client that
//! asks only for the old name gets HTTP 400 from the SDK. This front door listens on the public
//! port, adds the new name to such a client's handshake request, answers it with the name it
//! asked for, and from then on copies bytes both ways untouched; the SDK's server runs on an
//! internal port on the loopback.

use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// The protocol's first name, as older clients ask for it.
pub const LEGACY: &str = "foxglove.websocket.v1";
/// The name the SDK's server speaks.
pub const CURRENT: &str = "foxglove.sdk.v1";

/// Largest handshake head read (a browser's is well under 4 KiB).
const MAX_HEAD_BYTES: usize = 16 * 1024;

/// The public port's listener and its accepting thread; stopped (and joined) on drop.
#[derive(Debug)]
pub struct FrontDoor {
    port: u16,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl FrontDoor {
    /// Listens on `127.0.0.1:port` (0: any free port) and forwards every connection to the
    /// SDK's server on `127.0.0.1:upstream_port`.
    pub(crate) fn start(port: u16, upstream_port: u16) -> std::io::Result<Self> {
        let listener = TcpListener::bind(("127.0.0.1", port))?;
        let port = listener.local_addr()?.port();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("smarod-live-door".into())
            .spawn(move || {
                for client in listener.incoming() {
                    if flag.load(Ordering::SeqCst) {
                        break;
                    }
                    let Ok(client) = client else { continue };
                    let _ = std::thread::Builder::new()
                        .name("smarod-live-conn".into())
                        .spawn(move || {
                            let _ = forward(client, upstream_port);
                        });
                }
            })?;
        Ok(Self {
            port,
            stop,
            thread: Some(thread),
        })
    }

    /// The public port.
    pub(crate) fn port(&self) -> u16 {
        self.port
    }
}

impl Drop for FrontDoor {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wake the blocking accept.
        let _ = TcpStream::connect(("127.0.0.1", self.port));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Reads up to the end of an HTTP head (`\r\n\r\n`); returns the head and what followed it.
fn read_head(stream: &mut TcpStream) -> std::io::Result<(Vec<u8>, Vec<u8>)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            return Ok((buf, rest));
        }
        if buf.len() > MAX_HEAD_BYTES {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "handshake head too long",
            ));
        }
        let n = stream.read(&mut chunk)?;
        if n == 0 {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// The request head with the current name added where the client asked only for the legacy
/// one, and whether it did.
pub fn rewrite_request(head: &str) -> (String, bool) {
    let mut legacy = false;
    let lines: Vec<String> = head
        .split("\r\n")
        .map(|line| {
            let Some((name, value)) = line.split_once(':') else {
                return line.to_string();
            };
            if !name.trim().eq_ignore_ascii_case("sec-websocket-protocol") {
                return line.to_string();
            }
            let offered: Vec<&str> = value.split(',').map(str::trim).collect();
            if offered.contains(&LEGACY) && !offered.contains(&CURRENT) {
                legacy = true;
                format!("{name}: {}, {CURRENT}", value.trim())
            } else {
                line.to_string()
            }
        })
        .collect();
    (lines.join("\r\n"), legacy)
}

/// The response head with the current name answered as the legacy one.
pub fn rewrite_response(head: &str) -> String {
    head.split("\r\n")
        .map(|line| match line.split_once(':') {
            Some((name, value))
                if name.trim().eq_ignore_ascii_case("sec-websocket-protocol")
                    && value.trim() == CURRENT =>
            {
                format!("{name}: {LEGACY}")
            }
            _ => line.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\r\n")
}

/// One connection: the handshake, rewritten where needed, then bytes both ways.
fn forward(mut client: TcpStream, upstream_port: u16) -> std::io::Result<()> {
    client.set_read_timeout(Some(Duration::from_secs(10)))?;
    let (head, rest) = read_head(&mut client)?;
    let (head, legacy) = rewrite_request(&String::from_utf8_lossy(&head));
    let mut upstream = TcpStream::connect(("127.0.0.1", upstream_port))?;
    upstream.write_all(head.as_bytes())?;
    upstream.write_all(&rest)?;
    upstream.set_read_timeout(Some(Duration::from_secs(10)))?;
    let (answer, more) = read_head(&mut upstream)?;
    let answer = String::from_utf8_lossy(&answer).into_owned();
    let answer = if legacy {
        rewrite_response(&answer)
    } else {
        answer
    };
    client.write_all(answer.as_bytes())?;
    client.write_all(&more)?;
    client.set_read_timeout(None)?;
    upstream.set_read_timeout(None)?;
    let (mut c2, mut u2) = (client.try_clone()?, upstream.try_clone()?);
    let back = std::thread::Builder::new()
        .name("smarod-live-copy".into())
        .spawn(move || {
            let _ = std::io::copy(&mut u2, &mut c2);
            let _ = c2.shutdown(Shutdown::Write);
        })?;
    let _ = std::io::copy(&mut client, &mut upstream);
    let _ = upstream.shutdown(Shutdown::Write);
    let _ = back.join();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_legacy_client_is_offered_the_current_name_and_answered_with_its_own() {
        let head =
            "GET / HTTP/1.1\r\nHost: x\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";
        let (out, legacy) = rewrite_request(head);
        assert!(legacy);
        assert!(out.contains("Sec-WebSocket-Protocol: foxglove.websocket.v1, foxglove.sdk.v1\r\n"));
        let answer =
            "HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n";
        assert_eq!(
            rewrite_response(answer),
            "HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.websocket.v1\r\n\r\n"
        );
    }

    #[test]
    fn a_current_or_unrelated_client_passes_unchanged() {
        for head in [
            "GET / HTTP/1.1\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n",
            "GET / HTTP/1.1\r\nSec-WebSocket-Protocol: foxglove.websocket.v1, foxglove.sdk.v1\r\n\r\n",
            "GET / HTTP/1.1\r\nSec-WebSocket-Protocol: other.v2\r\n\r\n",
            "GET / HTTP/1.1\r\nHost: x\r\n\r\n",
        ] {
            let (out, legacy) = rewrite_request(head);
            assert!(!legacy, "{head}");
            assert_eq!(out, head);
        }
    }
}
