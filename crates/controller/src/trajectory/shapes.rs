//! The built-in drawings, sized to the robot's workspace (L = 120 mm: the reachable tip XY
//! disk has a radius of roughly 60–70 mm; the drawings stay within about 50 mm of the axis).

use super::{DrawPoint, Drawing, TrajectoryError};
use core::f64::consts::PI;

/// Names of the built-in drawings.
pub const BUILTIN_NAMES: [&str; 8] = ["heart", "w", "h", "u", "t", "whut", "circle", "square"];

/// Number of points of the heart, as in the paper (Figure 8A: "approximately 1,742").
pub const HEART_POINTS: usize = 1742;
/// Width of the heart, metres.
pub const HEART_WIDTH_M: f64 = 0.040;
/// Point spacing of every other drawing, metres (close to the heart's, 0.073 mm).
pub const SPACING_M: f64 = 7.5e-5;
/// Height of a single letter (`w`, `h`, `u`, `t`), metres.
pub const LETTER_HEIGHT_M: f64 = 0.040;
/// Height of each letter in `whut`, metres.
pub const WHUT_LETTER_HEIGHT_M: f64 = 0.024;
/// Gap between the letters of `whut`, metres.
pub const WHUT_GAP_M: f64 = 0.006;
/// Letter width over height.
const LETTER_ASPECT: f64 = 0.75;
/// Radius of the circle, metres.
pub const CIRCLE_RADIUS_M: f64 = 0.020;
/// Side of the square, metres.
pub const SQUARE_SIDE_M: f64 = 0.036;

pub(super) fn builtin(name: &str) -> Result<Drawing, TrajectoryError> {
    let lower = name.to_ascii_lowercase();
    let drawing = match lower.as_str() {
        "heart" => unlabelled("heart", heart()),
        "circle" => unlabelled("circle", circle()),
        "square" => unlabelled("square", square()),
        "w" | "h" | "u" | "t" => {
            let letter = lower.chars().next().unwrap_or('w');
            let pts =
                resample_keep_vertices(&glyph(letter, LETTER_HEIGHT_M, [0.0, 0.0]), SPACING_M);
            Drawing {
                name: lower.clone(),
                labels: vec![lower.to_ascii_uppercase()],
                points: pts
                    .into_iter()
                    .map(|xy_m| DrawPoint {
                        xy_m,
                        label: Some(0),
                    })
                    .collect(),
                times_s: None,
            }
        }
        "whut" => whut(),
        _ => {
            return Err(TrajectoryError::UnknownName {
                name: name.to_string(),
                expected: BUILTIN_NAMES.join(", "),
            });
        }
    };
    Ok(drawing)
}

fn unlabelled(name: &str, pts: Vec<[f64; 2]>) -> Drawing {
    Drawing {
        name: name.to_string(),
        labels: Vec::new(),
        points: pts
            .into_iter()
            .map(|xy_m| DrawPoint { xy_m, label: None })
            .collect(),
        times_s: None,
    }
}

/// The classic parametric heart x = 16 sin³t, y = 13 cos t − 5 cos 2t − 2 cos 3t − cos 4t,
/// centred on the axis, scaled to [`HEART_WIDTH_M`] and resampled to [`HEART_POINTS`] points
/// evenly spaced along its length (closed: the last point is the first). It starts at the
/// notch on top.
fn heart() -> Vec<[f64; 2]> {
    const DENSE: usize = 20_000;
    let scale = HEART_WIDTH_M / 32.0;
    // y spans [-17, 11.92] in the parametric units: centre it.
    let y_centre = (-17.0 + 11.923_252_4) / 2.0;
    let dense: Vec<[f64; 2]> = (0..=DENSE)
        .map(|i| {
            let t = 2.0 * PI * i as f64 / DENSE as f64;
            let x = 16.0 * t.sin().powi(3);
            let y =
                13.0 * t.cos() - 5.0 * (2.0 * t).cos() - 2.0 * (3.0 * t).cos() - (4.0 * t).cos();
            [x * scale, (y - y_centre) * scale]
        })
        .collect();
    resample_count(&dense, HEART_POINTS)
}

fn circle() -> Vec<[f64; 2]> {
    let n = ((2.0 * PI * CIRCLE_RADIUS_M) / SPACING_M).ceil() as usize;
    (0..=n)
        .map(|i| {
            let a = 2.0 * PI * i as f64 / n as f64;
            [CIRCLE_RADIUS_M * a.cos(), CIRCLE_RADIUS_M * a.sin()]
        })
        .collect()
}

fn square() -> Vec<[f64; 2]> {
    let h = SQUARE_SIDE_M / 2.0;
    let v = [[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]];
    resample_keep_vertices(&v, SPACING_M)
}

/// The vertices of a letter of height `height_m` centred on `centre_m`, as one continuous
/// stroke (H and T retrace part of themselves, since the robot has no pen to lift).
fn glyph(letter: char, height_m: f64, centre_m: [f64; 2]) -> Vec<[f64; 2]> {
    let w = LETTER_ASPECT / 2.0; // half width in letter units (height 1)
    let unit: Vec<[f64; 2]> = match letter {
        'w' => vec![
            [-w, 0.5],
            [-w / 2.0, -0.5],
            [0.0, 0.5],
            [w / 2.0, -0.5],
            [w, 0.5],
        ],
        'h' => vec![
            [-w, 0.5],
            [-w, -0.5],
            [-w, 0.0],
            [w, 0.0],
            [w, 0.5],
            [w, -0.5],
        ],
        'u' => {
            let r = w;
            let cy = -0.5 + r;
            let mut v = vec![[-w, 0.5]];
            for k in 0..=32 {
                let a = PI + PI * k as f64 / 32.0;
                v.push([r * a.cos(), cy + r * a.sin()]);
            }
            v.push([w, 0.5]);
            v
        }
        _ => vec![[-w, 0.5], [w, 0.5], [0.0, 0.5], [0.0, -0.5]],
    };
    unit.into_iter()
        .map(|[x, y]| [centre_m[0] + x * height_m, centre_m[1] + y * height_m])
        .collect()
}

/// W, H, U and T in a row, with pen-up moves (label `None`) between letters.
fn whut() -> Drawing {
    let h = WHUT_LETTER_HEIGHT_M;
    let width = LETTER_ASPECT * h;
    let total = 4.0 * width + 3.0 * WHUT_GAP_M;
    let mut points: Vec<DrawPoint> = Vec::new();
    for (k, letter) in ['w', 'h', 'u', 't'].into_iter().enumerate() {
        let cx = -total / 2.0 + width / 2.0 + k as f64 * (width + WHUT_GAP_M);
        let stroke = resample_keep_vertices(&glyph(letter, h, [cx, 0.0]), SPACING_M);
        if let (Some(last), Some(first)) = (points.last(), stroke.first()) {
            // Pen-up move from the end of the previous letter, both ends excluded.
            let pen_up = resample_keep_vertices(&[last.xy_m, *first], SPACING_M);
            let inner = pen_up.len().saturating_sub(1);
            points.extend(
                pen_up[1..inner]
                    .iter()
                    .map(|&xy_m| DrawPoint { xy_m, label: None }),
            );
        }
        points.extend(stroke.into_iter().map(|xy_m| DrawPoint {
            xy_m,
            label: Some(k),
        }));
    }
    Drawing {
        name: "whut".to_string(),
        labels: ["W", "H", "U", "T"].map(String::from).to_vec(),
        points,
        times_s: None,
    }
}

/// Resamples a polyline with points at most `spacing_m` apart, keeping every vertex.
pub(crate) fn resample_keep_vertices(vertices: &[[f64; 2]], spacing_m: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let Some(first) = vertices.first() else {
        return out;
    };
    out.push(*first);
    for seg in vertices.windows(2) {
        let [a, b] = [seg[0], seg[1]];
        let len = super::distance(a, b);
        let n = (len / spacing_m).ceil().max(1.0) as usize;
        for k in 1..=n {
            let f = k as f64 / n as f64;
            out.push([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]);
        }
    }
    out
}

/// Resamples a dense polyline to exactly `n` points evenly spaced along its length (both
/// ends kept).
fn resample_count(dense: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    if dense.len() < 2 || n < 2 {
        return dense.iter().copied().take(n.max(1)).collect();
    }
    let mut cumulative = Vec::with_capacity(dense.len());
    let mut s = 0.0;
    cumulative.push(0.0);
    for w in dense.windows(2) {
        s += super::distance(w[0], w[1]);
        cumulative.push(s);
    }
    let total = s;
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for i in 0..n {
        let target = total * i as f64 / (n - 1).max(1) as f64;
        while j + 2 < cumulative.len() && cumulative[j + 1] < target {
            j += 1;
        }
        let (s0, s1) = (cumulative[j], cumulative[j + 1]);
        let f = if s1 > s0 {
            ((target - s0) / (s1 - s0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (dense[j], dense[j + 1]);
        out.push([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]);
    }
    out
}
