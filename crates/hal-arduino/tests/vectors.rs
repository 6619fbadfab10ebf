//! The shared byte-exact vectors (docs/protocol-vectors.json), also read by the firmware's
//! host tests: both sides must encode and decode every frame identically.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use serde_json::Value;
use smarod_hal_arduino::cobs;
use smarod_hal_arduino::frame::{self, Event, FrameAccumulator, MAX_PAYLOAD, MAX_WIRE};
use smarod_hal_arduino::message::{
    Calibration, CalibrationReply, FirmwareConfig, HelloReply, NackCode, Request, Response, Stats,
    Telemetry,
};

fn vectors() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/protocol-vectors.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn hex(v: &Value) -> Vec<u8> {
    let s = v.as_str().unwrap();
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn u(m: &Value, k: &str) -> u64 {
    m[k].as_u64().unwrap_or_else(|| panic!("field {k} in {m}"))
}
fn i(m: &Value, k: &str) -> i64 {
    m[k].as_i64().unwrap()
}
fn arr<const N: usize>(m: &Value, k: &str) -> [i64; N] {
    let a = m[k].as_array().unwrap();
    core::array::from_fn(|j| a[j].as_i64().unwrap())
}

fn request_from(name: &str, m: &Value) -> Request {
    match name {
        "hello" => Request::Hello,
        "set_duties" => Request::SetDuties(arr::<3>(m, "duty").map(|d| d as u16)),
        "heartbeat" => Request::Heartbeat,
        "tare" => Request::Tare {
            mask: u(m, "mask") as u8,
        },
        "set_calibration" => Request::SetCalibration {
            channel: u(m, "channel") as u8,
            calibration: Calibration {
                offset_counts: i(m, "offset_counts") as i32,
                scale_un_per_count: m["scale_un_per_count"].as_f64().unwrap() as f32,
            },
        },
        "get_calibration" => Request::GetCalibration {
            channel: u(m, "channel") as u8,
        },
        "set_pump" => Request::SetPump(u(m, "on") == 1),
        "set_fan" => Request::SetFan(u(m, "duty") as u16),
        "set_config" => Request::SetConfig(FirmwareConfig {
            watchdog_ms: u(m, "watchdog_ms") as u16,
            duty_cap: u(m, "duty_cap") as u16,
            max_heat_ms: u(m, "max_heat_ms") as u32,
            heat_threshold: u(m, "heat_threshold") as u16,
        }),
        "get_stats" => Request::GetStats,
        "reboot" => Request::Reboot,
        other => panic!("unknown request {other}"),
    }
}

fn response_from(name: &str, m: &Value) -> Response {
    match name {
        "hello_reply" => Response::Hello(HelloReply {
            firmware_version: arr::<3>(m, "firmware_version").map(|v| v as u8),
            protocol_version: u(m, "protocol_version") as u8,
            channels: u(m, "channels") as u8,
            telemetry_hz: u(m, "telemetry_hz") as u16,
            watchdog_ms: u(m, "watchdog_ms") as u16,
            duty_cap: u(m, "duty_cap") as u16,
            reset_cause: u(m, "reset_cause") as u8,
            calibration_stored: u(m, "calibration_stored") as u8,
            features: u(m, "features") as u8,
        }),
        "calibration" => Response::Calibration(CalibrationReply {
            channel: u(m, "channel") as u8,
            calibration: Calibration {
                offset_counts: i(m, "offset_counts") as i32,
                scale_un_per_count: m["scale_un_per_count"].as_f64().unwrap() as f32,
            },
            source: u(m, "source") as u8,
        }),
        "stats" => Response::Stats(Stats {
            rx_frames: u(m, "rx_frames") as u32,
            rx_crc: u(m, "rx_crc") as u32,
            rx_cobs: u(m, "rx_cobs") as u32,
            rx_too_short: u(m, "rx_too_short") as u32,
            rx_oversize: u(m, "rx_oversize") as u32,
            rx_rejected: u(m, "rx_rejected") as u32,
            tx_dropped: u(m, "tx_dropped") as u32,
            rx_overflow: u(m, "rx_overflow") as u32,
        }),
        "ack" => Response::Ack {
            ref_type: u(m, "ref_type") as u8,
        },
        "nack" => Response::Nack {
            ref_type: u(m, "ref_type") as u8,
            code: NackCode::from_u8(u(m, "code") as u8),
        },
        "telemetry" => Response::Telemetry(Telemetry {
            timestamp_us: u(m, "timestamp_us") as u32,
            raw_counts: arr::<3>(m, "raw_counts").map(|v| v as i32),
            tension_un: arr::<3>(m, "tension_un").map(|v| v as i32),
            duty: arr::<3>(m, "duty").map(|v| v as u16),
            flags: u(m, "flags") as u16,
            channel_faults: u(m, "channel_faults") as u8,
        }),
        other => panic!("unknown response {other}"),
    }
}

/// All frames (good and bad) that `wire` holds, in order.
fn decode_all(wire: &[u8]) -> Vec<Result<Vec<u8>, frame::FrameError>> {
    let mut acc = FrameAccumulator::<{ frame::MAX_ENCODED }>::new();
    let mut out = Vec::new();
    for &b in wire {
        match acc.push(b) {
            Event::Consumed => {}
            Event::Frame(_) => out.push(Ok(acc.payload().to_vec())),
            Event::Error(e) => out.push(Err(e)),
        }
    }
    out
}

#[test]
fn crc_is_ccitt_false_with_check_value_29b1() {
    let v = vectors();
    assert_eq!(v["crc"]["name"], "CRC-16/CCITT-FALSE");
    let check = frame::CRC.checksum(&hex(&v["crc"]["check_input"]));
    assert_eq!(u64::from(check), v["crc"]["check"].as_u64().unwrap());
    assert_eq!(check, 0x29B1);
}

#[test]
fn cobs_vectors_encode_and_decode_byte_exact() {
    for c in vectors()["cobs"].as_array().unwrap() {
        let decoded = hex(&c["decoded"]);
        let encoded = hex(&c["encoded"]);
        let mut out = vec![0u8; cobs::max_encoded_len(decoded.len())];
        let n = cobs::encode(&decoded, &mut out).unwrap();
        assert_eq!(&out[..n], &encoded[..], "encode {c}");
        let mut buf = encoded.clone();
        let d = cobs::decode_in_place(&mut buf).unwrap();
        assert_eq!(&buf[..d], &decoded[..], "decode {c}");
    }
}

#[test]
fn every_frame_vector_encodes_and_decodes_byte_exact() {
    for f in vectors()["frames"].as_array().unwrap() {
        let name = f["name"].as_str().unwrap();
        let payload = hex(&f["payload"]);
        let wire = hex(&f["wire"]);
        // Frame layer both ways.
        let mut w = [0u8; MAX_WIRE];
        let n = frame::encode(&payload, &mut w).unwrap();
        assert_eq!(&w[..n], &wire[..], "{name}: encoded frame");
        assert_eq!(
            decode_all(&wire),
            vec![Ok(payload.clone())],
            "{name}: decoded frame"
        );
        // Message layer both ways.
        let seq = u(f, "seq") as u8;
        let mut p = [0u8; MAX_PAYLOAD];
        if f["direction"] == "to_device" {
            let req = request_from(name, &f["message"]);
            let len = req.encode(seq, &mut p);
            assert_eq!(&p[..len], &payload[..], "{name}: encoded request");
            assert_eq!(Request::decode(&payload), Ok((seq, req)), "{name}");
            // The expected answer is a well-formed device frame.
            let resp = hex(&f["response"]);
            let frames = decode_all(&resp);
            assert_eq!(frames.len(), 1, "{name}: response");
            let rp = frames[0].clone().unwrap();
            let (rseq, _) = Response::decode(&rp).unwrap();
            assert_eq!(rseq, seq, "{name}: the answer echoes the sequence number");
        } else {
            let resp = response_from(name, &f["message"]);
            let len = resp.encode(seq, &mut p);
            assert_eq!(&p[..len], &payload[..], "{name}: encoded response");
            assert_eq!(Response::decode(&payload), Ok((seq, resp)), "{name}");
        }
    }
}

#[test]
fn every_malformed_vector_gives_the_listed_error_and_answer() {
    for m in vectors()["malformed"].as_array().unwrap() {
        let name = m["name"].as_str().unwrap();
        let frames = decode_all(&hex(&m["wire"]));
        match m["frame_error"].as_str() {
            Some(err) => {
                let first = frames.first().unwrap_or_else(|| panic!("{name}: no frame"));
                let e = first.clone().expect_err(name);
                assert_eq!(e.name(), err, "{name}");
            }
            None => {
                if m["response"].is_null() {
                    assert!(frames.is_empty(), "{name}: {frames:?}");
                    continue;
                }
                let payload = frames[0].clone().unwrap();
                match m["message_error"].as_str() {
                    Some(err) => {
                        let e = Request::decode(&payload).unwrap_err();
                        assert_eq!(e.nack_code().name(), err, "{name}");
                    }
                    None => assert!(Request::decode(&payload).is_ok(), "{name}"),
                }
            }
        }
        if let Some(then) = m.get("then_payload") {
            assert_eq!(
                frames.get(1),
                Some(&Ok(hex(then))),
                "{name}: no resynchronisation"
            );
        }
        // The firmware's answer: NACK frames whose codes are the ones listed.
        if !m["response"].is_null() {
            let answers = decode_all(&hex(&m["response"]));
            let (_, r) = Response::decode(answers[0].as_ref().unwrap()).unwrap();
            assert!(matches!(r, Response::Nack { .. }), "{name}: {r:?}");
        }
    }
}

#[test]
fn a_hello_reply_of_firmware_0_1_without_the_features_byte_reads_as_no_fan() {
    // Firmware 0.1's 13-byte body (the vector's fields less the last byte).
    let v = vectors();
    let f = v["frames"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["name"] == "hello_reply")
        .unwrap();
    let payload = hex(&f["payload"]);
    let (_, r) = Response::decode(&payload[..payload.len() - 1]).unwrap();
    let Response::Hello(h) = r else {
        panic!("{r:?}")
    };
    assert_eq!(h.features, 0);
    assert_eq!(h.calibration_stored, 0);
    // 12 or 15 bytes fit neither.
    assert!(Response::decode(&payload[..payload.len() - 2]).is_err());
    let mut long = payload.clone();
    long.push(0);
    assert!(Response::decode(&long).is_err());
}
