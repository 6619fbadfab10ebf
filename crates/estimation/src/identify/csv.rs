//! Samples as CSV: reading a file of measured tips (columns checked by name, a spreadsheet's
//! byte-order mark accepted, each bad value named with its line) and writing one back.

use super::*;

/// The columns every sample file must have.
pub const REQUIRED_COLUMNS: [&str; 7] = [
    "f1_n", "f2_n", "f3_n", "load_g", "tip_x_mm", "tip_y_mm", "tip_z_mm",
];

/// Parses a sample CSV: a header line with [`REQUIRED_COLUMNS`] (in any order; extra columns
/// are ignored), optional `gravity_x,gravity_y,gravity_z` (a per-row gravity direction that
/// overrides `gravity`) and `heat_id` (an integer; rows with the same id were taken at the
/// same heating). Blank lines and lines starting with `#` are skipped. Units: N, g, mm.
/// A UTF-8 byte-order mark (a spreadsheet's) is skipped; a column named twice is refused.
pub fn parse_samples_csv(text: &str, gravity: Gravity) -> Result<Vec<Sample>, IdentifyError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((header_line, header)) = lines.next() else {
        return Err(IdentifyError::Csv {
            line: 1,
            message: format!(
                "the file is empty: expected a header with {}",
                REQUIRED_COLUMNS.join(",")
            ),
        });
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    if names.iter().any(|n| n.parse::<f64>().is_ok()) {
        return Err(IdentifyError::Csv {
            line: header_line,
            message: format!(
                "'{header}' holds a number where the header must name the columns: {}",
                REQUIRED_COLUMNS.join(",")
            ),
        });
    }
    if let Some((i, n)) = names
        .iter()
        .enumerate()
        .find(|(i, n)| names[..*i].contains(*n))
    {
        return Err(IdentifyError::Csv {
            line: header_line,
            message: format!("header names column '{n}' twice (column {})", i + 1),
        });
    }
    let find = |c: &str| names.iter().position(|n| *n == c);
    let missing: Vec<&str> = REQUIRED_COLUMNS
        .iter()
        .copied()
        .filter(|c| find(c).is_none())
        .collect();
    if !missing.is_empty() {
        return Err(IdentifyError::Csv {
            line: header_line,
            message: format!(
                "header lacks column(s) {}: required are {}",
                missing.join(","),
                REQUIRED_COLUMNS.join(",")
            ),
        });
    }
    let cols: Vec<usize> = REQUIRED_COLUMNS.iter().filter_map(|c| find(c)).collect();
    let gcols: Vec<usize> = ["gravity_x", "gravity_y", "gravity_z"]
        .iter()
        .filter_map(|c| find(c))
        .collect();
    if !gcols.is_empty() && gcols.len() != 3 {
        return Err(IdentifyError::Csv {
            line: header_line,
            message: "gravity columns must come as all of gravity_x,gravity_y,gravity_z or none"
                .into(),
        });
    }
    let heat_col = find("heat_id");
    let mut samples = Vec::new();
    for (line, text) in lines {
        let fields: Vec<&str> = text.split(',').map(str::trim).collect();
        let number = |col: usize| -> Result<f64, IdentifyError> {
            let name = names[col];
            let raw = fields.get(col).ok_or_else(|| IdentifyError::Csv {
                line,
                message: format!(
                    "{} fields, but column {name} is number {} of the header",
                    fields.len(),
                    col + 1
                ),
            })?;
            let v: f64 = raw.parse().map_err(|_| IdentifyError::Csv {
                line,
                message: format!("{name} = '{raw}' is not a number"),
            })?;
            if !v.is_finite() {
                return Err(IdentifyError::Csv {
                    line,
                    message: format!("{name} = {raw}: every value must be a finite number"),
                });
            }
            Ok(v)
        };
        let mut v = [0.0; 7];
        for (slot, &c) in v.iter_mut().zip(&cols) {
            *slot = number(c)?;
        }
        let tensions_n = [v[0], v[1], v[2]];
        for (i, t) in tensions_n.iter().enumerate() {
            if !(0.0..=smarod_cosserat::MAX_TENSION_N).contains(t) {
                return Err(IdentifyError::Csv {
                    line,
                    message: format!(
                        "f{}_n = {t} is out of range: must be within 0..={} N",
                        i + 1,
                        smarod_cosserat::MAX_TENSION_N
                    ),
                });
            }
        }
        let max_g = MAX_LOAD_KG * 1e3;
        if !(0.0..=max_g).contains(&v[3]) {
            return Err(IdentifyError::Csv {
                line,
                message: format!(
                    "load_g = {} is out of range: must be within 0..={max_g} g",
                    v[3]
                ),
            });
        }
        let g = if gcols.is_empty() {
            gravity
        } else {
            let d = [number(gcols[0])?, number(gcols[1])?, number(gcols[2])?];
            Gravity::new(d).map_err(|e| IdentifyError::Csv {
                line,
                message: format!("gravity {},{},{}: {e}", d[0], d[1], d[2]),
            })?
        };
        let heat_id = match heat_col {
            None => None,
            Some(c) => match fields.get(c).copied().unwrap_or("") {
                "" => None,
                raw => Some(raw.parse::<u64>().map_err(|_| IdentifyError::Csv {
                    line,
                    message: format!("heat_id = '{raw}' is not a non-negative integer"),
                })?),
            },
        };
        samples.push(Sample {
            line,
            tensions_n,
            load_kg: v[3] * 1e-3,
            tip_m: [v[4] * 1e-3, v[5] * 1e-3, v[6] * 1e-3],
            gravity: g,
            heat_id,
            motion: [TendonMotion::PullIn; 3],
        });
    }
    Ok(samples)
}

/// Writes samples as CSV in the format [`parse_samples_csv`] reads (with gravity columns,
/// and `heat_id` when any sample has one).
pub fn samples_to_csv(samples: &[Sample]) -> String {
    let heat = samples.iter().any(|s| s.heat_id.is_some());
    let mut out = String::from(
        "f1_n,f2_n,f3_n,load_g,tip_x_mm,tip_y_mm,tip_z_mm,gravity_x,gravity_y,gravity_z",
    );
    if heat {
        out.push_str(",heat_id");
    }
    out.push('\n');
    for s in samples {
        let g = s.gravity.unit();
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}",
            s.tensions_n[0],
            s.tensions_n[1],
            s.tensions_n[2],
            s.load_kg * 1e3,
            s.tip_m[0] * 1e3,
            s.tip_m[1] * 1e3,
            s.tip_m[2] * 1e3,
            g[0],
            g[1],
            g[2]
        ));
        if heat {
            out.push(',');
            if let Some(id) = s.heat_id {
                out.push_str(&id.to_string());
            }
        }
        out.push('\n');
    }
    out
}
