//! Flag parsing shared by the examples.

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
