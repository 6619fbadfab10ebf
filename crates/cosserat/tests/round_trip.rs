//! FK → IK round trip over random one- and two-tendon tension sets.

use proptest::prelude::*;
use smarod_cosserat::{FkInput, Friction, Guess, IkInput, Robot};

fn tension_set() -> impl Strategy<Value = [f64; 3]> {
    // One or two pulled tendons, 0–3 N (bends up to ~1.6 rad on the hanging robot, below the
    // bend of greatest lateral reach, where each XY target has a unique answer).
    (0usize..3, 0.0..3.0f64, prop_oneof![Just(0.0), 0.0..3.0f64]).prop_map(|(i, a, b)| {
        let mut t = [0.0; 3];
        t[i] = a;
        t[(i + 1) % 3] = b;
        t
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn fk_then_ik_returns_the_tensions(
        tensions in tension_set(),
        load_g in prop_oneof![Just(0.0), 0.0..30.0f64],
        mu in prop_oneof![Just(0.0), 0.0..0.3f64],
    ) {
        let robot = Robot { friction: if mu > 0.0 { Friction::Capstan { mu } } else { Friction::None }, ..Robot::paper() };
        let fk = robot
            .forward(&FkInput { load_kg: load_g * 1e-3, ..FkInput::new(tensions) }, &mut Guess::default())
            .unwrap();
        let [x, y, _] = fk.tip_position_m;
        let ik = robot
            .inverse(&IkInput { load_kg: load_g * 1e-3, ..IkInput::xy(x, y) }, &mut Guess::default())
            .unwrap();
        prop_assert!(ik.reachable);
        for i in 0..3 {
            prop_assert!((ik.tensions_n[i] - tensions[i]).abs() < 1e-6,
                "tendon {}: {} vs {}", i, ik.tensions_n[i], tensions[i]);
            prop_assert!((ik.tip_position_m[i] - fk.tip_position_m[i]).abs() < 1e-9,
                "tip axis {}: {} vs {}", i, ik.tip_position_m[i], fk.tip_position_m[i]);
        }
    }
}
