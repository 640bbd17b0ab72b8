//! Shared by the layout tests of the library (a unit test, for its private GPU structs) and of
//! the bench (benches/tests/gpu_layout.rs): the size and member offsets of a WGSL struct, parsed and
//! validated with naga, against a Rust struct's.

/// (size, [(member name, offset)]) of the WGSL struct `name` in `source`.
pub(crate) fn wgsl_layout(source: &str, name: &str) -> (u32, Vec<(String, u32)>) {
    let module =
        naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)));
    // Validation also proves the shader is well formed for the GPU.
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let m = members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect();
                return (*span, m);
            }
        }
    }
    panic!("struct {name} not found in WGSL");
}

#[allow(unused_macros, reason = "an includer may use wgsl_layout alone")]
macro_rules! check {
    ($source:expr, $wgsl:literal, $rust:ty, [$($field:ident),* $(,)?]) => {{
        let (size, members) = wgsl_layout(&$source, $wgsl);
        assert_eq!(size as usize, size_of::<$rust>(), "size of {}", $wgsl);
        let rust: Vec<(&str, usize)> = vec![$((stringify!($field), offset_of!($rust, $field))),*];
        for (name, offset) in rust {
            let wgsl = members
                .iter()
                .find(|(n, _)| n == name)
                .unwrap_or_else(|| panic!("{}.{name} missing in WGSL", $wgsl));
            assert_eq!(wgsl.1 as usize, offset, "offset of {}.{name}", $wgsl);
        }
    }};
}
