//! CSV drawings: `x_mm,y_mm[,t_s]`, one point a line.

use super::{DrawPoint, Drawing, TrajectoryError};

/// Largest |coordinate| accepted, millimetres: far outside the workspace, but it catches
/// files written in micrometres by mistake.
const MAX_ABS_MM: f64 = 1000.0;

pub(super) fn parse(name: &str, text: &str) -> Result<Drawing, TrajectoryError> {
    let mut points = Vec::new();
    let mut times: Vec<f64> = Vec::new();
    let mut columns: Option<usize> = None;
    let mut seen_data_or_header = false;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let fields: Vec<&str> = content.split(',').map(str::trim).collect();
        let numbers: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        let numbers = match numbers {
            Ok(n) => n,
            Err(_) if !seen_data_or_header => {
                // The first line may be a header (x_mm,y_mm[,t_s]).
                seen_data_or_header = true;
                if !(2..=3).contains(&fields.len()) {
                    return Err(csv_error(
                        line,
                        format!(
                            "header '{content}' has {} columns, expected x_mm,y_mm[,t_s]",
                            fields.len()
                        ),
                    ));
                }
                columns = Some(fields.len());
                continue;
            }
            Err(_) => {
                let bad = fields
                    .iter()
                    .find(|f| f.parse::<f64>().is_err())
                    .copied()
                    .unwrap_or(content);
                return Err(csv_error(line, format!("'{bad}' is not a number")));
            }
        };
        seen_data_or_header = true;
        let expected = *columns.get_or_insert(numbers.len());
        if !(2..=3).contains(&numbers.len()) {
            return Err(csv_error(
                line,
                format!(
                    "{} values, expected x_mm,y_mm or x_mm,y_mm,t_s",
                    numbers.len()
                ),
            ));
        }
        if numbers.len() != expected {
            return Err(csv_error(
                line,
                format!(
                    "{} values, but the file's first line has {expected}",
                    numbers.len()
                ),
            ));
        }
        for (v, what) in numbers.iter().zip(["x_mm", "y_mm", "t_s"]) {
            if !v.is_finite() {
                return Err(csv_error(line, format!("{what} = {v} is not finite")));
            }
        }
        let (x_mm, y_mm) = (numbers[0], numbers[1]);
        for (v, what) in [(x_mm, "x_mm"), (y_mm, "y_mm")] {
            if v.abs() > MAX_ABS_MM {
                return Err(csv_error(
                    line,
                    format!("{what} = {v} is beyond ±{MAX_ABS_MM} mm"),
                ));
            }
        }
        if let Some(&t_s) = numbers.get(2) {
            if t_s < 0.0 {
                return Err(csv_error(line, format!("t_s = {t_s} is negative")));
            }
            if let Some(&prev) = times.last()
                && t_s < prev
            {
                return Err(csv_error(
                    line,
                    format!("t_s = {t_s} is before the previous point's {prev} s"),
                ));
            }
            times.push(t_s);
        }
        points.push(DrawPoint {
            xy_m: [x_mm * 1e-3, y_mm * 1e-3],
            label: None,
        });
    }
    if points.is_empty() {
        return Err(TrajectoryError::Empty {
            name: name.to_string(),
        });
    }
    Ok(Drawing {
        name: name.to_string(),
        labels: Vec::new(),
        times_s: (columns == Some(3)).then_some(times),
        points,
    })
}

fn csv_error(line: usize, message: String) -> TrajectoryError {
    TrajectoryError::Csv { line, message }
}
