//! Property tests of the codec: no input panics the decoder, encode → decode is the identity.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use proptest::prelude::*;
use smarod_hal_arduino::cobs;
use smarod_hal_arduino::frame::{
    self, Event, FrameAccumulator, MAX_PAYLOAD, MAX_WIRE, MIN_PAYLOAD,
};
use smarod_hal_arduino::message::{Request, Response};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn arbitrary_bytes_never_panic_the_decoder(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let mut acc = FrameAccumulator::<{ frame::MAX_ENCODED }>::new();
        for &b in &bytes {
            if let Event::Frame(n) = acc.push(b) {
                prop_assert!(n <= MAX_PAYLOAD);
                let _ = Request::decode(acc.payload());
                let _ = Response::decode(acc.payload());
            }
        }
        let mut buf = bytes.clone();
        let _ = cobs::decode_in_place(&mut buf);
    }

    #[test]
    fn encode_then_decode_is_the_identity(payload in proptest::collection::vec(any::<u8>(), MIN_PAYLOAD..=MAX_PAYLOAD)) {
        let mut wire = [0u8; MAX_WIRE];
        let n = frame::encode(&payload, &mut wire).unwrap();
        prop_assert!(n <= MAX_WIRE);
        prop_assert!(wire[..n - 1].iter().all(|&b| b != 0));
        let mut acc = FrameAccumulator::<{ frame::MAX_ENCODED }>::new();
        let mut got = None;
        for &b in &wire[..n] {
            if let Event::Frame(_) = acc.push(b) {
                got = Some(acc.payload().to_vec());
            }
        }
        prop_assert_eq!(got, Some(payload));
    }

    #[test]
    fn a_good_frame_after_garbage_is_recovered(
        garbage in proptest::collection::vec(any::<u8>(), 0..300),
        duties in proptest::array::uniform3(0u16..=10_000),
        seq in any::<u8>(),
    ) {
        let mut p = [0u8; MAX_PAYLOAD];
        let len = Request::SetDuties(duties).encode(seq, &mut p);
        let mut wire = [0u8; MAX_WIRE];
        let n = frame::encode(&p[..len], &mut wire).unwrap();
        let mut stream = garbage.clone();
        stream.push(0);
        stream.extend_from_slice(&wire[..n]);
        let mut acc = FrameAccumulator::<{ frame::MAX_ENCODED }>::new();
        let mut last = None;
        for &b in &stream {
            if let Event::Frame(_) = acc.push(b) {
                last = Some(acc.payload().to_vec());
            }
        }
        let last = last.unwrap();
        prop_assert_eq!(Request::decode(&last), Ok((seq, Request::SetDuties(duties))));
    }

    #[test]
    fn request_messages_round_trip(duties in proptest::array::uniform3(any::<u16>()), seq in any::<u8>(), mask in any::<u8>()) {
        for req in [Request::SetDuties(duties), Request::Tare { mask }, Request::Hello, Request::SetPump(mask & 1 == 1)] {
            let mut p = [0u8; MAX_PAYLOAD];
            let n = req.encode(seq, &mut p);
            prop_assert_eq!(Request::decode(&p[..n]), Ok((seq, req)));
        }
    }
}
