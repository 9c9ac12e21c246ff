//! The live view's front door: every client of the Foxglove WebSocket protocol is served,
//! whichever name of the protocol it offers.
//!
//! The Foxglove SDK's server (the `foxglove` crate) answers only the protocol's new names,
//! `foxglove.sdk.v1` and `foxglove.sdk.v1.1`, and refuses with HTTP 400 a client that offers
//! only the original name, `foxglove.websocket.v1`: Foxglove's own npm client library
//! (`@foxglove/ws-protocol`) and the viewers built on it (Lichtblick among them). The two
//! names are one protocol (Foxglove's stated position, 2025). The front door listens on the
//! user's port and forwards every connection to the SDK's server on a port of its own; in the
//! opening handshake of a client that offered only the original name, it offers
//! `foxglove.sdk.v1` for it and answers with the name the client asked for. After the
//! handshake it copies bytes both ways and reads nothing.
//!
//! It runs on threads of the recorder, never on the loop.

use std::io::{self, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// The protocol's original name, which the SDK's server does not know.
pub const ORIGINAL: &str = "foxglove.websocket.v1";
/// The name the SDK's server knows for the same protocol.
pub const SDK: &str = "foxglove.sdk.v1";

/// The largest HTTP head a handshake may have.
const MAX_HEAD: usize = 16 * 1024;
/// How long a client may take to send its opening handshake.
const HANDSHAKE_WITHIN: Duration = Duration::from_secs(10);
/// How often the door looks for a new connection or the order to close.
const POLL: Duration = Duration::from_millis(20);

/// The open door: ends its acceptor when dropped (connections end with the server).
#[derive(Debug)]
pub struct FrontDoor {
    port: u16,
    close: Arc<AtomicBool>,
    acceptor: Option<JoinHandle<()>>,
}

impl FrontDoor {
    /// Listens on `address` (port 0: any free one) and forwards to `server`.
    pub fn open(address: SocketAddr, server: SocketAddr) -> io::Result<FrontDoor> {
        let listener = TcpListener::bind(address)?;
        listener.set_nonblocking(true)?;
        let port = listener.local_addr()?.port();
        let close = Arc::new(AtomicBool::new(false));
        let closing = close.clone();
        let acceptor = std::thread::Builder::new()
            .name("live-door".into())
            .spawn(move || accept(&listener, server, &closing))?;
        Ok(FrontDoor {
            port,
            close,
            acceptor: Some(acceptor),
        })
    }

    /// The port clients connect to.
    pub fn port(&self) -> u16 {
        self.port
    }
}

impl Drop for FrontDoor {
    fn drop(&mut self) {
        self.close.store(true, Ordering::Relaxed);
        if let Some(a) = self.acceptor.take() {
            let _ = a.join();
        }
    }
}

fn accept(listener: &TcpListener, server: SocketAddr, close: &AtomicBool) {
    while !close.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((client, _)) => {
                let spawned = std::thread::Builder::new().name("live-conn".into()).spawn(move || {
                    if let Err(e) = forward(client, server) {
                        eprintln!("live view: a connection ended: {e}");
                    }
                });
                if let Err(e) = spawned {
                    eprintln!("live view: cannot serve a connection: {e}");
                }
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => std::thread::sleep(POLL),
            Err(e) => {
                eprintln!("live view: accepting a connection: {e}");
                std::thread::sleep(POLL);
            }
        }
    }
}

/// One client's connection: its handshake renamed where needed, then bytes both ways.
fn forward(mut client: TcpStream, server: SocketAddr) -> io::Result<()> {
    client.set_nonblocking(false)?;
    // A client that connects and says nothing does not hold its thread for the run.
    client.set_read_timeout(Some(HANDSHAKE_WITHIN))?;
    let (request, rest) = read_head(&mut client)?;
    client.set_read_timeout(None)?;
    let (request, renamed) = offer_known_name(&request);
    let mut upstream = TcpStream::connect(server)?;
    upstream.write_all(request.as_bytes())?;
    upstream.write_all(&rest)?;
    let (response, rest) = read_head(&mut upstream)?;
    let response = if renamed {
        answer_with_original_name(&response)
    } else {
        response
    };
    client.write_all(response.as_bytes())?;
    client.write_all(&rest)?;
    let (mut c_in, mut u_out) = (client.try_clone()?, upstream.try_clone()?);
    let up = std::thread::Builder::new().name("live-conn-up".into()).spawn(move || {
        let _ = io::copy(&mut c_in, &mut u_out);
        let _ = u_out.shutdown(Shutdown::Write);
    })?;
    let _ = io::copy(&mut upstream, &mut client);
    let _ = client.shutdown(Shutdown::Both);
    let _ = upstream.shutdown(Shutdown::Both);
    let _ = up.join();
    Ok(())
}

/// Reads an HTTP head (to its blank line); returns it and the bytes read past it.
fn read_head(stream: &mut TcpStream) -> io::Result<(String, Vec<u8>)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            let head = String::from_utf8(buf)
                .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "an HTTP head that is not UTF-8"))?;
            return Ok((head, rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("an HTTP head longer than {MAX_HEAD} bytes"),
            ));
        }
        let n = stream.read(&mut chunk)?;
        if n == 0 {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "closed during the handshake",
            ));
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// The `Sec-WebSocket-Protocol` lines of `head`, with the names each offers.
fn protocol_lines(head: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    head.split("\r\n").enumerate().filter_map(|(i, line)| {
        let (name, value) = line.split_once(':')?;
        name.trim()
            .eq_ignore_ascii_case("sec-websocket-protocol")
            .then(|| (i, value.split(',').map(str::trim).collect()))
    })
}

/// The request with `foxglove.sdk.v1` offered in place of the original name, when the client
/// offered the original name and none of the SDK's; and whether it was.
pub fn offer_known_name(request: &str) -> (String, bool) {
    let offered: Vec<&str> = protocol_lines(request).flat_map(|(_, names)| names).collect();
    let knows_sdk = offered.iter().any(|n| n.starts_with("foxglove.sdk."));
    if knows_sdk || !offered.contains(&ORIGINAL) {
        return (request.to_string(), false);
    }
    (rename(request, ORIGINAL, SDK), true)
}

/// The response with the original name where the server answered `foxglove.sdk.v1`.
pub fn answer_with_original_name(response: &str) -> String {
    rename(response, SDK, ORIGINAL)
}

/// `head` with the protocol name `from` replaced by `to` in its `Sec-WebSocket-Protocol` lines.
fn rename(head: &str, from: &str, to: &str) -> String {
    let lines: Vec<usize> = protocol_lines(head).map(|(i, _)| i).collect();
    head.split("\r\n")
        .enumerate()
        .map(|(i, line)| {
            if !lines.contains(&i) {
                return line.to_string();
            }
            let (name, value) = line.split_once(':').unwrap_or((line, ""));
            let names: Vec<&str> = value
                .split(',')
                .map(str::trim)
                .map(|n| if n == from { to } else { n })
                .collect();
            format!("{name}: {}", names.join(", "))
        })
        .collect::<Vec<_>>()
        .join("\r\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    const OLD: &str = "GET / HTTP/1.1\r\nHost: x\r\nsec-websocket-protocol: foxglove.websocket.v1\r\n\r\n";

    #[test]
    fn a_client_offering_only_the_original_name_is_offered_the_sdk_name_for() {
        let (request, renamed) = offer_known_name(OLD);
        assert!(renamed);
        assert_eq!(
            request,
            "GET / HTTP/1.1\r\nHost: x\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n"
        );
        let response = "HTTP/1.1 101 Switching Protocols\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n";
        assert_eq!(
            answer_with_original_name(response),
            "HTTP/1.1 101 Switching Protocols\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n"
        );
    }

    #[test]
    fn a_client_that_knows_an_sdk_name_or_no_foxglove_name_is_left_as_it_is() {
        for request in [
            "GET / HTTP/1.1\r\nSec-WebSocket-Protocol: foxglove.websocket.v1, foxglove.sdk.v1.1\r\n\r\n",
            "GET / HTTP/1.1\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n",
            "GET / HTTP/1.1\r\nSec-WebSocket-Protocol: chat\r\n\r\n",
            "GET / HTTP/1.1\r\nHost: x\r\n\r\n",
        ] {
            assert_eq!(offer_known_name(request), (request.to_string(), false));
        }
    }
}
