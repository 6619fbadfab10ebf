//! `smarod sense`: replay reproduces a log's estimate with the same robot file and differs
//! with another; `--live` serves the run to a Foxglove WebSocket client.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::ErrorKind;
use std::net::TcpStream;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn smarod(dir: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run smarod")
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn replay_reproduces_the_logged_estimate_with_the_same_robot_and_differs_with_another() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("a.toml"),
        "[rod]\nyoungs_modulus_pa = 60.0e9\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("b.toml"),
        "[rod]\nyoungs_modulus_pa = 70.0e9\n",
    )
    .unwrap();
    let run = json_of(&smarod(
        dir.path(),
        &[
            "sense",
            "--robot",
            "a.toml",
            "--mu",
            "0.1",
            "--duration-s",
            "6",
            "--period-s",
            "6",
            "--seed",
            "3",
            "--out",
            "run.mcap",
            "--json",
        ],
    ));
    assert_eq!(run["source"], "simulator");
    assert!(run["cycles"].as_u64().unwrap() >= 300, "{run}");
    // The run's own metrics against the tracker are real numbers (the replay must give the
    // same ones below).
    for key in [
        "coverage_2sigma",
        "max_error_mm",
        "mean_error_mm",
        "mean_sigma_mm",
    ] {
        assert!(
            run[key].as_f64().is_some_and(f64::is_finite),
            "{key}: {run}"
        );
    }

    let same = json_of(&smarod(
        dir.path(),
        &[
            "sense",
            "--replay",
            "run.mcap",
            "--robot",
            "a.toml",
            "--mu",
            "0.1",
            "--out",
            "same.mcap",
            "--json",
        ],
    ));
    assert_eq!(same["source"], "replay");
    assert_eq!(same["cycles"], run["cycles"]);
    assert_eq!(same["max_diff_from_log_mm"].as_f64(), Some(0.0), "{same}");
    assert_eq!(same["tip_mm"], run["tip_mm"]);
    // The same estimate against the same logged tracker: the same metrics, bit for bit.
    for key in [
        "coverage_2sigma",
        "max_error_mm",
        "mean_error_mm",
        "mean_sigma_mm",
    ] {
        assert_eq!(same[key], run[key], "{key}");
    }
    assert!(dir.path().join("same.mcap").exists());

    let other = json_of(&smarod(
        dir.path(),
        &[
            "sense", "--replay", "run.mcap", "--robot", "b.toml", "--mu", "0.1", "--no-log",
            "--json",
        ],
    ));
    let diff = other["max_diff_from_log_mm"].as_f64().unwrap();
    assert!(
        diff > 0.05,
        "another robot file moved the estimate by only {diff} mm"
    );
}

#[test]
fn sense_refuses_bad_duties_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = smarod(dir.path(), &["sense", "--duties", "0.2,1.5,0", "--no-log"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("1.5"));
}

/// A free local port (bound, then released for the child).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

type Ws = tungstenite::WebSocket<TcpStream>;

/// A WebSocket handshake offering `subprotocol`; the socket and the subprotocol answered.
fn handshake(port: u16, stream: TcpStream, subprotocol: &str) -> Result<(Ws, String), String> {
    use tungstenite::client::IntoClientRequest;
    let mut request = format!("ws://127.0.0.1:{port}/")
        .into_client_request()
        .map_err(|e| e.to_string())?;
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        subprotocol.parse().map_err(|_| "header")?,
    );
    let (ws, response) =
        tungstenite::client(request, stream).map_err(|e| format!("handshake: {e}"))?;
    let proto = response
        .headers()
        .get("Sec-WebSocket-Protocol")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    Ok((ws, proto))
}

#[test]
#[cfg(feature = "live")]
fn live_serves_the_backbone_to_a_foxglove_websocket_client() {
    use tungstenite::Message;

    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let mut child = Command::new(env!("CARGO_BIN_EXE_smarod"))
        .current_dir(dir.path())
        .args([
            "sense",
            "--live",
            "--live-port",
            &port.to_string(),
            "--duration-s",
            "8",
            "--no-log",
            "--json",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(8);
    let result = (|| -> Result<(), String> {
        // Connect (the server may take a moment to bind).
        let stream = loop {
            match TcpStream::connect(("127.0.0.1", port)) {
                Ok(s) => break s,
                Err(_) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(50))
                }
                Err(e) => return Err(format!("connect: {e}")),
            }
        };
        stream
            .set_read_timeout(Some(Duration::from_millis(500)))
            .map_err(|e| e.to_string())?;
        // The protocol's first name only, as older Foxglove releases and Lichtblick ask.
        let (mut ws, proto) = handshake(port, stream, "foxglove.websocket.v1")?;
        if proto != "foxglove.websocket.v1" {
            return Err(format!(
                "subprotocol {proto:?} for a foxglove.websocket.v1 client"
            ));
        }
        // And the SDK's current name, on a second connection.
        let second = TcpStream::connect(("127.0.0.1", port)).map_err(|e| e.to_string())?;
        let (_, proto) = handshake(port, second, "foxglove.sdk.v1")?;
        if proto != "foxglove.sdk.v1" {
            return Err(format!(
                "subprotocol {proto:?} for a foxglove.sdk.v1 client"
            ));
        }
        let mut backbone: Option<u64> = None;
        let mut subscribed = false;
        let mut advertised_topics = std::collections::BTreeSet::new();
        while Instant::now() < deadline {
            let msg = match ws.read() {
                Ok(m) => m,
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
                {
                    continue;
                }
                Err(e) => return Err(format!("read: {e}")),
            };
            match msg {
                Message::Text(text) => {
                    let v: serde_json::Value =
                        serde_json::from_str(text.as_str()).map_err(|e| e.to_string())?;
                    if v["op"] == "advertise" {
                        for ch in v["channels"].as_array().into_iter().flatten() {
                            // Every live channel carries the run log's schema for its topic.
                            let topic = ch["topic"].as_str().unwrap_or_default();
                            let (name, schema) = smarod_controller::log::schema(topic);
                            let advertised: serde_json::Value =
                                serde_json::from_str(ch["schema"].as_str().unwrap_or("null"))
                                    .map_err(|e| format!("{topic} schema: {e}"))?;
                            if ch["schemaName"] != name || advertised != schema {
                                return Err(format!(
                                    "{topic}: live schema {} {advertised} is not the log's {name} {schema}",
                                    ch["schemaName"]
                                ));
                            }
                            advertised_topics.insert(topic.to_string());
                            if ch["topic"] == "/robot/backbone" {
                                if ch["schemaName"] != "foxglove.SceneUpdate" {
                                    return Err(format!("backbone schema {}", ch["schemaName"]));
                                }
                                backbone = ch["id"].as_u64();
                            }
                        }
                    }
                }
                Message::Binary(bytes)
                    // opcode 1: message data, then the subscription id (u32 LE).
                    if subscribed && bytes.len() > 13 && bytes[0] == 1 => {
                        let sub = u32::from_le_bytes([bytes[1], bytes[2], bytes[3], bytes[4]]);
                        let body: serde_json::Value =
                            serde_json::from_slice(&bytes[13..]).map_err(|e| e.to_string())?;
                        if sub == 7 && body["entities"][0]["lines"][0]["points"].is_array() {
                            let served: std::collections::BTreeSet<String> =
                                smarod_live::SERVED.iter().map(|t| t.to_string()).collect();
                            if advertised_topics != served {
                                return Err(format!(
                                    "advertised {advertised_topics:?}, served {served:?}"
                                ));
                            }
                            return Ok(());
                        }
                    }
                _ => {}
            }
            if let (Some(id), false) = (backbone, subscribed) {
                let sub = serde_json::json!({
                    "op": "subscribe",
                    "subscriptions": [{"id": 7, "channelId": id}],
                });
                ws.send(Message::Text(sub.to_string().into()))
                    .map_err(|e| format!("subscribe: {e}"))?;
                subscribed = true;
            }
        }
        Err(format!(
            "no backbone message before the deadline (advertised: {backbone:?}, subscribed: {subscribed})"
        ))
    })();
    let _ = child.kill();
    let _ = child.wait();
    result.unwrap();
}
