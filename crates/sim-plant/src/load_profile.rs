//! A carried load that changes over time: the plant's secret, never the controller's.
//!
//! Written `T:G,T:G,...` (the CLI's `--load-profile` and the plant config's
//! `[robot] load_profile`): plant time in s from the start of the drawing, a colon, the mass in
//! grams. Linear between points, the first value before the first point, held after the last;
//! a step is two points at the same time (the later one holds from that time on).
//!
//! ```
//! use smarod_sim_plant::load_profile::LoadProfile;
//! let p = LoadProfile::parse("0:0,60:20", 0.5).unwrap();
//! assert!((p.mass_kg_at(30.0) - 0.010).abs() < 1e-12);
//! assert!((p.mass_kg_at(100.0) - 0.020).abs() < 1e-12);
//! let step = LoadProfile::parse("0:0,30:0,30:10", 0.5).unwrap();
//! assert_eq!(step.mass_kg_at(29.9), 0.0);
//! assert!((step.mass_kg_at(30.0) - 0.010).abs() < 1e-12);
//! ```

use serde::Serialize;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// Where a plant's [`LoadProfile`] starts, plant time in s, shared between the plant and the
/// job that knows when its drawing starts (the plant cannot know it). 0 (the plant's start)
/// unless set; `f64::INFINITY` holds the profile's first value until a start is set.
#[derive(Debug, Clone, Default)]
pub struct ProfileOrigin(Arc<AtomicU64>);

impl ProfileOrigin {
    /// Sets the start, plant time in s.
    pub fn set_s(&self, plant_time_s: f64) {
        self.0.store(plant_time_s.to_bits(), Ordering::SeqCst);
    }

    /// The start, plant time in s.
    pub fn get_s(&self) -> f64 {
        f64::from_bits(self.0.load(Ordering::SeqCst))
    }
}

/// Why a load profile was refused (one line: the value and the limit).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LoadProfileError {
    /// No point at all.
    #[error("'{0}' has no point: give T:G pairs (plant time s : grams), e.g. 0:0,60:20")]
    Empty(String),
    /// A pair is not `T:G`.
    #[error("'{0}' is not a T:G pair (plant time s : grams), e.g. 60:20")]
    Malformed(String),
    /// A time or mass is not a number.
    #[error("'{pair}': {what} '{text}' is not a number")]
    NotANumber {
        /// The pair.
        pair: String,
        /// `time` or `mass`.
        what: &'static str,
        /// The text that did not parse.
        text: String,
    },
    /// A time is negative or not finite.
    #[error("'{pair}': time {time_s} s is out of range: must be finite and >= 0 s")]
    BadTime {
        /// The pair.
        pair: String,
        /// The time, s.
        time_s: f64,
    },
    /// A time is earlier than the one before it.
    #[error("'{pair}': time {time_s} s comes after {previous_s} s: times must not decrease")]
    Unsorted {
        /// The pair.
        pair: String,
        /// Its time, s.
        time_s: f64,
        /// The time of the pair before, s.
        previous_s: f64,
    },
    /// A mass is negative, not finite or above the plant's load limit.
    #[error("'{pair}': {mass_g} g is out of range: must be within 0..={limit_g} g")]
    BadMass {
        /// The pair.
        pair: String,
        /// The mass, g.
        mass_g: f64,
        /// The plant's load limit, g.
        limit_g: f64,
    },
}

/// Points of (plant time from the start of the drawing, s; carried mass, kg), times not
/// decreasing.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoadProfile {
    points: Vec<(f64, f64)>,
}

impl LoadProfile {
    /// Parses `T:G,T:G,...` (s, g), refusing a mass outside `0..=max_load_kg`.
    pub fn parse(text: &str, max_load_kg: f64) -> Result<Self, LoadProfileError> {
        let limit_g = max_load_kg * 1e3;
        let mut points: Vec<(f64, f64)> = Vec::new();
        for pair in text.split(',').map(str::trim) {
            if pair.is_empty() && text.trim().is_empty() {
                break;
            }
            let (t_text, g_text) = pair
                .split_once(':')
                .ok_or_else(|| LoadProfileError::Malformed(pair.to_string()))?;
            let number = |what, s: &str| {
                s.trim()
                    .parse::<f64>()
                    .map_err(|_| LoadProfileError::NotANumber {
                        pair: pair.to_string(),
                        what,
                        text: s.trim().to_string(),
                    })
            };
            let time_s = number("time", t_text)?;
            let mass_g = number("mass", g_text)?;
            if !(time_s.is_finite() && time_s >= 0.0) {
                return Err(LoadProfileError::BadTime {
                    pair: pair.to_string(),
                    time_s,
                });
            }
            if let Some(&(previous_s, _)) = points.last() {
                if time_s < previous_s {
                    return Err(LoadProfileError::Unsorted {
                        pair: pair.to_string(),
                        time_s,
                        previous_s,
                    });
                }
            }
            if !(mass_g.is_finite() && (0.0..=limit_g).contains(&mass_g)) {
                return Err(LoadProfileError::BadMass {
                    pair: pair.to_string(),
                    mass_g,
                    limit_g,
                });
            }
            points.push((time_s, mass_g * 1e-3));
        }
        if points.is_empty() {
            return Err(LoadProfileError::Empty(text.to_string()));
        }
        Ok(Self { points })
    }

    /// The points, (s, kg).
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// The same profile with `kg` more at every point: the load carried in all, when something
    /// else (an object gripped by the pump) is carried besides it.
    pub fn plus_kg(&self, kg: f64) -> Self {
        Self {
            points: self.points.iter().map(|&(t, m)| (t, m + kg)).collect(),
        }
    }

    /// The largest mass of the profile, kg.
    pub fn max_kg(&self) -> f64 {
        self.points.iter().map(|&(_, m)| m).fold(0.0, f64::max)
    }

    /// The carried mass `time_s` after the start of the drawing, kg.
    pub fn mass_kg_at(&self, time_s: f64) -> f64 {
        let pts = &self.points;
        // The last point at or before the time (the later of a step's two).
        let after = pts.partition_point(|&(t, _)| t <= time_s);
        match after {
            0 => pts[0].1,
            n if n == pts.len() => pts[n - 1].1,
            n => {
                let (t0, m0) = pts[n - 1];
                let (t1, m1) = pts[n];
                m0 + (m1 - m0) * (time_s - t0) / (t1 - t0)
            }
        }
    }

    /// The times at which the mass starts to change (the start of each ramp, each step), s.
    pub fn change_starts_s(&self) -> Vec<f64> {
        let mut out: Vec<f64> = Vec::new();
        for w in self.points.windows(2) {
            if w[1].1 != w[0].1 && out.last() != Some(&w[0].0) {
                out.push(w[0].0);
            }
        }
        out
    }

    /// The times at which each change has ended (the end of each ramp, each step), s.
    pub fn change_ends_s(&self) -> Vec<f64> {
        let mut out: Vec<f64> = Vec::new();
        for w in self.points.windows(2) {
            if w[1].1 != w[0].1 {
                if let Some(last) = out.last_mut() {
                    if *last == w[0].0 {
                        *last = w[1].0;
                        continue;
                    }
                }
                out.push(w[1].0);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_is_linear_and_held_after_the_last_point() {
        let p = LoadProfile::parse("10:0, 70:20", 0.5).unwrap();
        assert_eq!(p.mass_kg_at(0.0), 0.0);
        assert!((p.mass_kg_at(40.0) - 0.010).abs() < 1e-12);
        assert!((p.mass_kg_at(1e4) - 0.020).abs() < 1e-12);
        assert_eq!(p.change_starts_s(), vec![10.0]);
        assert_eq!(p.change_ends_s(), vec![70.0]);
    }

    #[test]
    fn a_profile_plus_a_mass_keeps_its_times_and_shifts_every_mass() {
        let p = LoadProfile::parse("0:0,20:0,20:10,60:5", 0.5).unwrap();
        let q = p.plus_kg(0.020);
        assert!((q.mass_kg_at(10.0) - 0.020).abs() < 1e-12);
        assert!((q.mass_kg_at(40.0) - 0.0275).abs() < 1e-12);
        assert_eq!(q.change_starts_s(), p.change_starts_s());
        assert!((p.max_kg() - 0.010).abs() < 1e-12);
        assert!((q.max_kg() - 0.030).abs() < 1e-12);
    }

    #[test]
    fn a_step_is_two_points_at_one_time() {
        let p = LoadProfile::parse("0:0,50:0,50:10,100:10,100:0", 0.5).unwrap();
        assert_eq!(p.mass_kg_at(49.999), 0.0);
        assert!((p.mass_kg_at(50.0) - 0.010).abs() < 1e-12);
        assert!((p.mass_kg_at(99.0) - 0.010).abs() < 1e-12);
        assert_eq!(p.mass_kg_at(100.0), 0.0);
        assert_eq!(p.change_starts_s(), vec![50.0, 100.0]);
        assert_eq!(p.change_ends_s(), vec![50.0, 100.0]);
    }

    #[test]
    fn bad_profiles_are_refused_naming_the_value_and_the_limit() {
        let cases = [
            (
                "0:0,60:-5",
                "-5 g is out of range: must be within 0..=500 g",
            ),
            (
                "0:0,60:600",
                "600 g is out of range: must be within 0..=500 g",
            ),
            ("-1:0", "time -1 s is out of range"),
            ("60:0,30:5", "time 30 s comes after 60 s"),
            ("60-5", "'60-5' is not a T:G pair"),
            ("60:x", "mass 'x' is not a number"),
            ("", "has no point"),
            ("0:0,,5:1", "'' is not a T:G pair"),
        ];
        for (text, want) in cases {
            let e = LoadProfile::parse(text, 0.5).unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
