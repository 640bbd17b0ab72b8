//! Flag parsing and the `main` shape shared by the examples.

use std::process::ExitCode;

/// Parses the flags with `parse` (an empty error means `--help`), runs `run`, prints its
/// report, and maps the outcome to the exit status: 0 done, 1 failed (the error on stderr),
/// 2 bad flags (with `usage`).
pub fn main<A>(
    usage: &str,
    parse: impl FnOnce() -> Result<A, String>,
    run: impl FnOnce(A) -> Result<String, Box<dyn std::error::Error>>,
) -> ExitCode {
    let args = match parse() {
        Ok(a) => a,
        Err(e) if e.is_empty() => {
            println!("{usage}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("error: {e}\n{usage}");
            return ExitCode::from(2);
        }
    };
    match run(args) {
        Ok(report) => {
            print!("{report}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Parses `v`, the value of `flag`, as a comma-separated list of finite numbers whose length is
/// one of `counts`.
///
/// # Errors
/// A message naming the flag when a number is malformed or the count is wrong.
#[allow(dead_code)] // not every example takes a list of numbers
pub fn floats(flag: &str, v: &str, counts: &[usize]) -> Result<Vec<f32>, String> {
    let f: Vec<f32> = v
        .split(',')
        .map(|x| x.trim().parse::<f32>().ok().filter(|f| f.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("{flag}: `{v}` is not a list of numbers"))?;
    if counts.contains(&f.len()) {
        Ok(f)
    } else {
        Err(format!("{flag}: `{v}` needs {counts:?} numbers"))
    }
}

/// Parses `v`, the value of `flag`, as a finite number of metres, at least 0 (`zero_ok`) or
/// above it.
///
/// # Errors
/// A message naming the flag and the bound when the value is not such a number.
#[allow(dead_code)] // not every example takes a length
pub fn metres(flag: &str, v: &str, zero_ok: bool) -> Result<f32, String> {
    v.parse()
        .ok()
        .filter(|r: &f32| r.is_finite() && (*r > 0.0 || (zero_ok && *r == 0.0)))
        .ok_or_else(|| {
            let bound = if zero_ok { "≥ 0" } else { "above 0" };
            format!("{flag}: `{v}` is not a number of metres {bound}")
        })
}

/// Parses `v`, the value of `flag`, as `WxH` with both sides between 1 and `max`.
///
/// # Errors
/// A message naming the flag when the value is malformed or out of range.
#[allow(dead_code)] // not every example takes a size
pub fn size(flag: &str, v: &str, max: u32) -> Result<(u32, u32), String> {
    let parsed = v
        .split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)));
    match parsed {
        None => Err(format!("{flag}: `{v}` is not WxH")),
        Some((w, h)) if w == 0 || h == 0 || w > max || h > max => {
            Err(format!("{flag}: {v} must be between 1x1 and {max}x{max}"))
        }
        Some(wh) => Ok(wh),
    }
}
