//! Feeds arbitrary bytes to the frame accumulator and every frame it yields to both message
//! decoders; a decoded message must re-encode to the same payload.
#![no_main]

use libfuzzer_sys::fuzz_target;
use smarod_hal_arduino::frame::{Event, FrameAccumulator, MAX_ENCODED, MAX_PAYLOAD};
use smarod_hal_arduino::message::{Request, Response};

fuzz_target!(|data: &[u8]| {
    let mut acc = FrameAccumulator::<MAX_ENCODED>::new();
    for &b in data {
        if let Event::Frame(n) = acc.push(b) {
            assert!(n <= MAX_PAYLOAD);
            let payload = acc.payload();
            let mut out = [0u8; MAX_PAYLOAD];
            if let Ok((seq, r)) = Request::decode(payload) {
                let len = r.encode(seq, &mut out);
                // SetPump decodes any non-zero byte as "on"; everything else is exact.
                if !matches!(r, Request::SetPump(true)) {
                    assert_eq!(&out[..len], payload);
                }
            }
            if let Ok((seq, r)) = Response::decode(payload) {
                let len = r.encode(seq, &mut out);
                assert_eq!(&out[..len], payload);
            }
        }
    }
});
