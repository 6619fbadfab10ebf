//! Identification samples from an MCAP run log (`smarod identify --from-log`): every cycle
//! with a tracked (in simulation: true) tip becomes a sample of (measured tensions, carried
//! load, tip). The load is the run's `/load/estimate` of that cycle — in simulation the load
//! the controller was told, which is the true load unless the run used `--assume-load-g`.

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
        let load_kg = log
            .load
            .iter()
            .rev()
            .find(|l| l.time_s <= m.time_s)
            .map_or(0.0, |l| l.load_kg);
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
