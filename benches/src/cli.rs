//! Flag parsing and the `main` shape shared by the bench's programs (`benches/examples/`) and
//! the viewer (`examples/viewer/`).
//!
//! The parsers refuse, with a message naming the flag, input that could only render nothing:
//! numbers that are not finite, empty sizes, a camera whose eye is on its target, a light of
//! no range.

use std::ops::RangeInclusive;
use std::process::ExitCode;

use glam::Vec3;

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

/// Parses `v`, the value of `flag`, as a whole number in `range`.
///
/// # Errors
/// A message naming the flag and the range when the value is not such a number.
pub fn whole(flag: &str, v: &str, range: RangeInclusive<u64>) -> Result<u64, String> {
    v.parse().ok().filter(|n| range.contains(n)).ok_or_else(|| {
        format!(
            "{flag}: `{v}` is not a whole number from {} to {}",
            range.start(),
            range.end()
        )
    })
}

/// Parses `v`, the value of `flag`, as a finite number of metres, at least 0 (`zero_ok`) or
/// above it.
///
/// # Errors
/// A message naming the flag and the bound when the value is not such a number.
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

/// Parses `v`, the value of `flag`, as a camera `EX,EY,EZ,TX,TY,TZ`: the eye and the point it
/// looks at, finite and apart (an eye on its target looks nowhere, and the picture would be
/// one flat colour).
///
/// # Errors
/// A message naming the flag when the numbers are malformed or the eye is on the target.
pub fn camera(flag: &str, v: &str) -> Result<(Vec3, Vec3), String> {
    let f = floats(flag, v, &[6])?;
    let (eye, target) = (Vec3::new(f[0], f[1], f[2]), Vec3::new(f[3], f[4], f[5]));
    // Zero when the two coincide, or are so far apart that their difference overflows.
    if (target - eye).normalize_or_zero() == Vec3::ZERO {
        return Err(format!(
            "{flag}: the eye in `{v}` is on its target, so the camera looks nowhere; give a target apart from the eye"
        ));
    }
    Ok((eye, target))
}

/// Parses `v`, the value of `flag`, as a direction `X,Y,Z`, returned of unit length: finite and
/// not zero.
///
/// # Errors
/// A message naming the flag when the numbers are malformed or name no direction.
pub fn direction(flag: &str, v: &str) -> Result<Vec3, String> {
    let f = floats(flag, v, &[3])?;
    // Zero for the zero vector, and where the length overflows.
    let d = Vec3::new(f[0], f[1], f[2]).normalize_or_zero();
    if d == Vec3::ZERO {
        return Err(format!("{flag}: `{v}` is not a direction"));
    }
    Ok(d)
}

/// Parses `v`, the value of `flag`, as a point light `X,Y,Z[,RANGE]`: a finite position and,
/// when given, a range above zero (a light of no range lights nothing).
///
/// # Errors
/// A message naming the flag when the numbers are malformed or the range is not above zero.
pub fn light(flag: &str, v: &str) -> Result<(Vec3, Option<f32>), String> {
    let f = floats(flag, v, &[3, 4])?;
    let range = f.get(3).copied();
    if range.is_some_and(|r| r <= 0.0) {
        return Err(format!("{flag}: range in `{v}` must be above zero"));
    }
    Ok((Vec3::new(f[0], f[1], f[2]), range))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_of_numbers_are_finite_and_counted() {
        assert_eq!(floats("--x", "1, 2,3", &[3]), Ok(vec![1.0, 2.0, 3.0]));
        for bad in ["1,2", "1,2,x", "1,2,nan", "1,2,inf", "1,2,1e39", ""] {
            assert!(floats("--x", bad, &[3]).unwrap_err().starts_with("--x:"), "{bad}");
        }
    }

    #[test]
    fn a_camera_needs_its_eye_apart_from_its_target() {
        assert_eq!(
            camera("--camera", "0,1,2,0,0,0"),
            Ok((Vec3::new(0.0, 1.0, 2.0), Vec3::ZERO))
        );
        for on_target in ["0,0,0,0,0,0", "1,2,3,1,2,3", "-3e38,0,0,3e38,0,0"] {
            let e = camera("--camera", on_target).unwrap_err();
            assert!(e.contains("is on its target"), "{on_target}: {e}");
        }
        assert!(camera("--camera", "0,0,0,0,0,nan")
            .unwrap_err()
            .contains("not a list of numbers"));
        assert!(camera("--camera", "0,0,0,0,0")
            .unwrap_err()
            .contains("needs [6] numbers"));
    }

    #[test]
    fn a_direction_is_not_zero() {
        assert_eq!(direction("--axis", "0,0,2"), Ok(Vec3::Z));
        for bad in ["0,0,0", "3e38,3e38,3e38", "0,0,nan"] {
            assert!(direction("--axis", bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_light_has_a_range_above_zero() {
        assert_eq!(light("--light", "1,2,3"), Ok((Vec3::new(1.0, 2.0, 3.0), None)));
        assert_eq!(
            light("--light", "1,2,3,4"),
            Ok((Vec3::new(1.0, 2.0, 3.0), Some(4.0)))
        );
        for bad in ["1,2,3,0", "1,2,3,-1"] {
            assert!(
                light("--light", bad).unwrap_err().contains("must be above zero"),
                "{bad}"
            );
        }
        assert!(light("--light", "1,2,inf").is_err());
    }

    #[test]
    fn whole_numbers_are_in_range() {
        assert_eq!(whole("--n", "3", 1..=32), Ok(3));
        for bad in ["0", "33", "-1", "1.5", "x", ""] {
            assert_eq!(
                whole("--n", bad, 1..=32),
                Err(format!("--n: `{bad}` is not a whole number from 1 to 32"))
            );
        }
    }

    #[test]
    fn sizes_and_lengths_refuse_nothing_and_non_finite() {
        assert_eq!(size("--size", "640x360", 4096), Ok((640, 360)));
        for bad in ["0x360", "640x0", "0x0", "5000x10", "640", "ax3"] {
            assert!(size("--size", bad, 4096).is_err(), "{bad}");
        }
        assert_eq!(metres("--r", "0", true), Ok(0.0));
        for bad in ["0", "-1", "nan", "inf", "x"] {
            assert!(metres("--r", bad, false).is_err(), "{bad}");
        }
    }
}
