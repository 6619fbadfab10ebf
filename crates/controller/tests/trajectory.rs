//! Built-in drawings, CSV parsing and time parametrisation.
#![allow(clippy::unwrap_used, clippy::panic)] // tests may unwrap (STANDARDS.md), helpers included

use smarod_controller::trajectory::{BUILTIN_NAMES, Drawing, Timing, TrajectoryError};

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[test]
fn heart_has_the_papers_1742_points_and_takes_about_two_minutes() {
    let heart = Drawing::builtin("heart").unwrap();
    assert_eq!(heart.points.len(), 1742);
    let first = heart.points[0].xy_m;
    let last = heart.points[1741].xy_m;
    assert!(dist(first, last) < 1e-9, "the heart is closed");
    let t = heart.timed(&constant_1mm_s()).unwrap();
    // 127.7 mm at 1 mm/s plus a 1 s dwell at each of its two cusps.
    assert!(
        (110.0..=135.0).contains(&t.duration_s()),
        "heart lasts {} s",
        t.duration_s()
    );
    assert!(t.max_speed_m_per_s() <= 1.0e-3 * (1.0 + 1e-9));
}

#[test]
fn heart_points_are_evenly_spaced() {
    let heart = Drawing::builtin("heart").unwrap();
    let gaps: Vec<f64> = heart
        .points
        .windows(2)
        .map(|w| dist(w[0].xy_m, w[1].xy_m))
        .collect();
    let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
    assert!((mean - 0.0733e-3).abs() < 0.001e-3, "mean gap {mean} m");
    // Equal arcs give equal chords except where the path turns back on itself (the two
    // cusps), where a chord across the turn is shorter.
    let even = gaps
        .iter()
        .filter(|g| (*g / mean - 1.0).abs() < 0.01)
        .count();
    assert!(
        even >= gaps.len() - 4,
        "{even} of {} gaps are even",
        gaps.len()
    );
    assert!(gaps.iter().all(|g| *g <= mean * 1.001));
}

#[test]
fn every_builtin_stays_inside_the_reachable_disk() {
    for name in BUILTIN_NAMES {
        let d = Drawing::builtin(name).unwrap();
        assert!(d.points.len() > 100, "{name} has {} points", d.points.len());
        let r_max = d
            .points
            .iter()
            .map(|p| p.xy_m[0].hypot(p.xy_m[1]))
            .fold(0.0, f64::max);
        assert!(r_max < 0.050, "{name} reaches {r_max} m from the axis");
        assert!(r_max > 0.010, "{name} is only {r_max} m across");
    }
}

#[test]
fn whut_labels_each_letter_and_leaves_pen_up_moves_unlabelled() {
    let d = Drawing::builtin("whut").unwrap();
    assert_eq!(d.labels, ["W", "H", "U", "T"]);
    // Labels run 0, None..., 1, None..., 2, None..., 3 in order.
    let mut runs: Vec<Option<usize>> = Vec::new();
    for p in &d.points {
        if runs.last() != Some(&p.label) {
            runs.push(p.label);
        }
    }
    assert_eq!(runs, [Some(0), None, Some(1), None, Some(2), None, Some(3)]);
    // Letters go left to right.
    let mean_x = |k: usize| {
        let xs: Vec<f64> = d
            .points
            .iter()
            .filter(|p| p.label == Some(k))
            .map(|p| p.xy_m[0])
            .collect();
        xs.iter().sum::<f64>() / xs.len() as f64
    };
    assert!(mean_x(0) < mean_x(1) && mean_x(1) < mean_x(2) && mean_x(2) < mean_x(3));
}

#[test]
fn single_letters_are_labelled_with_their_letter() {
    for (name, label) in [("w", "W"), ("h", "H"), ("u", "U"), ("t", "T")] {
        let d = Drawing::builtin(name).unwrap();
        assert_eq!(d.labels, [label]);
        assert!(d.points.iter().all(|p| p.label == Some(0)));
    }
}

#[test]
fn square_takes_its_perimeter_over_the_speed_plus_a_dwell_per_corner() {
    let d = Drawing::builtin("square").unwrap();
    let timing = Timing {
        max_speed_m_per_s: 2.0e-3,
        corner_dwell_s: 1.5,
        ..constant_1mm_s()
    };
    let t = d.timed(&timing).unwrap();
    let perimeter = d.length_m();
    assert!((perimeter - 4.0 * 0.036).abs() < 1e-9);
    // Start and end at the same corner; the three corners in between get a dwell each.
    let expected = perimeter / 2.0e-3 + 3.0 * 1.5;
    assert!(
        (t.duration_s() - expected).abs() < 1e-6,
        "{}",
        t.duration_s()
    );
    assert_eq!(t.points.len(), d.points.len() + 3);
    // The reference holds still at a corner during its dwell.
    let corner = d
        .points
        .iter()
        .position(|p| (p.xy_m[0] - 0.018).abs() < 1e-12)
        .unwrap();
    let arrive = t.points[corner].time_s;
    let a = t.sample(arrive + 0.1).xy_m;
    let b = t.sample(arrive + 1.4).xy_m;
    assert!(dist(a, [0.018, -0.018]) < 1e-12 && dist(b, [0.018, -0.018]) < 1e-12);
}

#[test]
fn sample_interpolates_and_holds_the_ends() {
    let d = Drawing::from_csv("line", "0,0\n10,0\n").unwrap();
    let t = d
        .timed(&Timing {
            max_speed_m_per_s: 1e-3,
            ..Timing::default()
        })
        .unwrap();
    assert!((t.duration_s() - 10.0).abs() < 1e-9);
    assert!((t.sample(2.5).xy_m[0] - 2.5e-3).abs() < 1e-12);
    assert_eq!(t.sample(-1.0).xy_m, [0.0, 0.0]);
    assert_eq!(t.sample(99.0).xy_m, [0.01, 0.0]);
}

#[test]
fn csv_with_header_and_times_keeps_the_given_times() {
    let text = "x_mm,y_mm,t_s\n# a comment\n1,2,5\n\n3,4,7.5\n5,6,9\n";
    let d = Drawing::from_csv("f", text).unwrap();
    assert_eq!(d.points.len(), 3);
    assert!((d.points[1].xy_m[0] - 3e-3).abs() < 1e-15);
    let t = d.timed(&Timing::default()).unwrap();
    let times: Vec<f64> = t.points.iter().map(|p| p.time_s).collect();
    assert_eq!(times, [0.0, 2.5, 4.0]);
}

#[test]
fn csv_errors_name_the_line_and_the_value() {
    let err = Drawing::from_csv("f", "x_mm,y_mm\n1,2\n3,abc\n").unwrap_err();
    assert_eq!(
        err,
        TrajectoryError::Csv {
            line: 3,
            message: "'abc' is not a number".into()
        }
    );
    let err = Drawing::from_csv("f", "1,2\n3,4,5\n").unwrap_err();
    assert!(matches!(err, TrajectoryError::Csv { line: 2, .. }), "{err}");
    let err = Drawing::from_csv("f", "1,2,3\n3,4,1\n").unwrap_err();
    assert!(
        err.to_string().starts_with("line 2: t_s = 1 is before"),
        "{err}"
    );
    let err = Drawing::from_csv("f", "1\n").unwrap_err();
    assert!(matches!(err, TrajectoryError::Csv { line: 1, .. }), "{err}");
    let err = Drawing::from_csv("f", "# nothing\n").unwrap_err();
    assert!(matches!(err, TrajectoryError::Empty { .. }));
    let err = Drawing::from_csv("f", "1,2\n5000,0\n").unwrap_err();
    assert!(err.to_string().contains("5000"), "{err}");
}

#[test]
fn unknown_names_and_bad_speeds_are_refused() {
    let err = Drawing::builtin("star").unwrap_err();
    assert!(err.to_string().contains("'star'") && err.to_string().contains("heart"));
    let d = Drawing::builtin("circle").unwrap();
    let err = d
        .timed(&Timing {
            max_speed_m_per_s: 0.0,
            ..Timing::default()
        })
        .unwrap_err();
    assert!(matches!(err, TrajectoryError::BadTiming { .. }), "{err}");
}

#[test]
fn ease_in_starts_slow_and_reaches_full_speed_after_the_ramp() {
    let d = Drawing::from_csv(
        "line",
        "0,0\n1,0\n2,0\n3,0\n4,0\n5,0\n6,0\n7,0\n8,0\n9,0\n10,0\n",
    )
    .unwrap();
    let plain = d
        .timed(&Timing {
            max_speed_m_per_s: 1e-3,
            ease_in_m: 0.0,
            ..Timing::default()
        })
        .unwrap();
    let eased = d
        .timed(&Timing {
            max_speed_m_per_s: 1e-3,
            ease_in_m: 4e-3,
            ..Timing::default()
        })
        .unwrap();
    // The first millimetre runs at the floor speed (a fifth of the maximum, via its midpoint
    // at 0.5 mm: 0.125 → clamped to 0.2), the last ones at full speed.
    let first = eased.points[1].time_s - eased.points[0].time_s;
    assert!((first - 1.0 / 0.2).abs() < 1e-9, "{first}");
    let last = eased.points[10].time_s - eased.points[9].time_s;
    assert!((last - 1.0).abs() < 1e-9, "{last}");
    assert!(eased.duration_s() > plain.duration_s() + 3.0);
    assert!(
        d.timed(&Timing {
            ease_in_m: f64::NAN,
            ..Timing::default()
        })
        .is_err()
    );
}

/// 1 mm/s with no ease-in (the library default eases in over 3 mm at 0.8 mm/s): timings these
/// tests can compute by hand.
fn constant_1mm_s() -> Timing {
    Timing {
        max_speed_m_per_s: 1e-3,
        ease_in_m: 0.0,
        ..Timing::default()
    }
}
