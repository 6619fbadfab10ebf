//! Identification samples from an MCAP run log (`smarod identify --from-log`): every cycle
//! with a tracked (in simulation: true) tip becomes a sample of (measured tensions, carried
//! load, tip). The load is the plant's own of that cycle where the log has it (`/load/true`:
//! a simulated run whose load changes, told or not), else the run's `/load/estimate` — on the
//! robot the load it was told; in simulation without a profile the load the controller was
//! told, which is the true load unless the run used `--assume-load-g`.

use crate::identify::{IdentifyError, Sample};
use smarod_controller::log::LogData;
use smarod_cosserat::{Gravity, MAX_LOAD_KG, MAX_TENSION_N, TendonMotion};

/// Samples of `log`, at most `max_samples` of them evenly spread over the run (cycles whose
/// tensions are outside 0–7 N are skipped). `line` of a sample is its cycle number (1-based), which errors then name as its line.
pub fn samples_from_log(
    log: &LogData,
    gravity: Gravity,
    max_samples: usize,
) -> Result<Vec<Sample>, IdentifyError> {
    let log_error = IdentifyError::Log;
    if log.true_tip.is_empty() {
        return Err(log_error(
            "the log has no /tip/true messages (no tracked tip): nothing to fit".into(),
        ));
    }
    // The plant's own load when the log has it: an online estimate or a held belief is what
    // the controller used, not what hung on the tip.
    let mut loads = LoadAt {
        loads: if log.true_load.is_empty() {
            &log.load
        } else {
            &log.true_load
        },
        next: 0,
        kg: 0.0,
    };
    // Cycles are logged together: match by time.
    let mut candidates = Vec::new();
    let mut tip_index = 0;
    for (cycle, m) in log.measured.iter().enumerate() {
        while tip_index < log.true_tip.len() && log.true_tip[tip_index].time_s < m.time_s {
            tip_index += 1;
        }
        let Some(tip) = log.true_tip.get(tip_index) else {
            break;
        };
        if tip.time_s != m.time_s {
            continue;
        }
        let load_kg = loads.at(m.time_s);
        let ok = m
            .tension_n
            .iter()
            .all(|t| t.is_finite() && (0.0..=MAX_TENSION_N).contains(t))
            && tip.position_m.iter().all(|v| v.is_finite())
            && load_kg.is_finite()
            && (0.0..=MAX_LOAD_KG).contains(&load_kg);
        if ok {
            candidates.push(Sample {
                line: cycle + 1,
                tensions_n: m.tension_n,
                load_kg,
                tip_m: tip.position_m,
                gravity,
                heat_id: None,
                motion: [TendonMotion::PullIn; 3],
            });
        }
    }
    if candidates.is_empty() {
        return Err(log_error(
            "no cycle of the log has both measured tensions in 0..=7 N and a tracked tip".into(),
        ));
    }
    let n = candidates.len();
    let take = max_samples.max(1).min(n);
    Ok((0..take).map(|i| candidates[i * n / take]).collect())
}

/// The last load logged at or before a time, for times that do not decrease.
struct LoadAt<'a> {
    loads: &'a [smarod_controller::log::LoadMsg],
    next: usize,
    kg: f64,
}

impl LoadAt<'_> {
    fn at(&mut self, time_s: f64) -> f64 {
        while let Some(l) = self.loads.get(self.next).filter(|l| l.time_s <= time_s) {
            self.kg = l.load_kg;
            self.next += 1;
        }
        self.kg
    }
}
