//! Wall time of the whole heart (1,742 points, 140 s of plant time at 50 Hz) through the
//! tracking loop, with and without the MCAP log, on a first-order tension plant (the loop's
//! own cost: IK + FK + controllers + log; the simulated SMA plant adds its own).

use criterion::{Criterion, criterion_group, criterion_main};
use smarod_controller::log::{LogOptions, RunLog};
use smarod_controller::track::{FnController, TrackConfig, Tracker};
use smarod_controller::trajectory::{Drawing, ProjectionOptions, Timing, project};
use smarod_controller::{ErrorKind, Hardware, HardwareError, Measurement, StatusFlags};
use smarod_cosserat::Robot;

#[derive(Debug, thiserror::Error)]
#[error("bench plant: {0}")]
struct PlantError(ErrorKind);

impl HardwareError for PlantError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

/// T' = (6 N · duty − T) / 0.4 s per spring, integrated exactly.
#[derive(Default)]
struct Plant {
    time_s: f64,
    tensions_n: [f64; 3],
    duties: [f64; 3],
}

impl Hardware for Plant {
    type Error = PlantError;
    fn read(&mut self) -> Result<Measurement, PlantError> {
        Ok(Measurement {
            time_s: self.time_s,
            tensions_n: self.tensions_n,
            status: StatusFlags(0),
            tracked_tip_m: None,
        })
    }
    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), PlantError> {
        self.duties = duties;
        Ok(())
    }
    fn set_pump(&mut self, _on: bool) -> Result<(), PlantError> {
        Ok(())
    }
    fn tare(&mut self) -> Result<(), PlantError> {
        Ok(())
    }
    fn now_s(&self) -> f64 {
        self.time_s
    }
    fn wait_until(&mut self, time_s: f64) -> Result<(), PlantError> {
        let dt = time_s - self.time_s;
        if dt > 0.0 {
            let decay = (-dt / 0.4f64).exp();
            for i in 0..3 {
                let target = 6.0 * self.duties[i];
                self.tensions_n[i] = target + (self.tensions_n[i] - target) * decay;
            }
            self.time_s = time_s;
        }
        Ok(())
    }
}

fn pi() -> FnController<impl FnMut(f64, f64, f64) -> f64> {
    let mut integral = 0.0;
    FnController(move |desired: f64, measured: f64, dt: f64| {
        let e = desired - measured;
        integral = (integral + e * dt).clamp(-1.0, 1.0);
        desired / 6.0 + 0.5 * e + 1.5 * integral
    })
}

fn bench(c: &mut Criterion) {
    let robot = Robot::paper();
    let Ok(trajectory) = Drawing::builtin("heart").and_then(|d| d.timed(&Timing::default())) else {
        return;
    };
    let Ok(projected) = project(&trajectory, &robot, &ProjectionOptions::default()) else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("smarod-bench-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let mut group = c.benchmark_group("track");
    group.sample_size(10);
    group.bench_function("project_heart", |b| {
        b.iter(|| project(&trajectory, &robot, &ProjectionOptions::default()).is_ok())
    });
    group.bench_function("heart_no_log", |b| {
        b.iter(|| {
            let mut plant = Plant::default();
            let mut controllers = [pi(), pi(), pi()];
            Tracker::new(&robot, &projected, TrackConfig::default())
                .and_then(|t| t.run(&mut plant, &mut controllers))
                .is_ok()
        })
    });
    group.bench_function("heart_with_log", |b| {
        b.iter(|| {
            let mut plant = Plant::default();
            let mut controllers = [pi(), pi(), pi()];
            let Ok(log) = RunLog::create(
                &dir.join("heart.mcap"),
                &serde_json::json!({}),
                LogOptions::default(),
            ) else {
                return false;
            };
            Tracker::new(&robot, &projected, TrackConfig::default())
                .map(|t| t.with_log(log))
                .and_then(|t| t.run(&mut plant, &mut controllers))
                .is_ok()
        })
    });
    group.finish();
    if let Ok(meta) = std::fs::metadata(dir.join("heart.mcap")) {
        println!("heart log: {} bytes", meta.len());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
