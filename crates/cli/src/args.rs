//! Shared argument parsing: comma-separated number lists that may start with a minus sign.

/// Parses `N` comma-separated finite numbers (`-37.5,4`). Used as a clap `value_parser`,
/// together with `allow_hyphen_values = true` so a leading minus is not taken for a flag.
pub fn parse_list<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "expected {N} comma-separated numbers, got {} in '{s}'",
            parts.len()
        ));
    }
    let mut out = [0.0; N];
    for (slot, p) in out.iter_mut().zip(&parts) {
        let v: f64 = p
            .parse()
            .map_err(|_| format!("'{p}' is not a number (in '{s}')"))?;
        *slot = v;
    }
    Ok(out)
}

/// An XY or XYZ point as typed on the command line.
#[derive(Debug, Clone, PartialEq)]
pub struct Point(pub Vec<f64>);

/// Parses 2 or 3 comma-separated numbers (an XY or XYZ point).
pub fn parse_point(s: &str) -> Result<Point, String> {
    let n = s.split(',').count();
    match n {
        2 => parse_list::<2>(s).map(|a| Point(a.to_vec())),
        3 => parse_list::<3>(s).map(|a| Point(a.to_vec())),
        _ => Err(format!(
            "expected 2 or 3 comma-separated numbers, got {n} in '{s}'"
        )),
    }
}

/// One or more numbers as typed on the command line (`20,95,0`).
#[derive(Debug, Clone, PartialEq)]
pub struct Numbers(pub Vec<f64>);

/// Parses one or more comma-separated numbers.
pub fn parse_numbers(s: &str) -> Result<Numbers, String> {
    s.split(',')
        .map(str::trim)
        .map(|p| {
            p.parse::<f64>()
                .map_err(|_| format!("'{p}' is not a number (in '{s}')"))
        })
        .collect::<Result<Vec<f64>, String>>()
        .map(Numbers)
}

/// Refuses an output path that cannot be written (its folder missing, or a folder itself)
/// before any work starts, as bad input naming the flag: `flag` is how the user gave it.
pub fn check_output(flag: &str, path: &std::path::Path) -> crate::error::CliResult<()> {
    smarod_jobs::check_output_path(path)
        .map_err(|e| crate::error::CliError::BadInput(format!("{flag} {e}")))
}

/// Parses a serial port path: anything but an empty or blank string (the OS's own error for a
/// missing device comes when it is opened).
pub fn parse_port(s: &str) -> Result<String, String> {
    if s.trim().is_empty() {
        Err("the serial port path is empty (e.g. /dev/ttyACM0; `smarod ports` lists them)".into())
    } else {
        Ok(s.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_parse_with_a_leading_minus() {
        assert_eq!(parse_list::<2>("-37.5,4").unwrap(), [-37.5, 4.0]);
        assert_eq!(parse_point("-1, -2 ,3").unwrap().0, vec![-1.0, -2.0, 3.0]);
    }

    #[test]
    fn wrong_counts_and_words_are_refused() {
        assert!(parse_list::<3>("1,2").unwrap_err().contains("expected 3"));
        assert!(
            parse_list::<2>("1,x")
                .unwrap_err()
                .contains("'x' is not a number")
        );
        assert!(parse_point("1").is_err());
        assert_eq!(parse_numbers("20, -5").unwrap().0, vec![20.0, -5.0]);
        assert!(parse_numbers("20,,5").is_err());
    }
}
