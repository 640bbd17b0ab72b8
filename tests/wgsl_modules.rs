//! Every WGSL composition a user (or the library itself) can ask for parses and validates with
//! naga, and the composer's rules hold: each module once, directives first, bindings where
//! asked, typed errors for what cannot compose.

use dpsm::reflection::ProbeKind;
use dpsm::wgsl::{compose_pass, module_names, pass_names, Bindings, ComposeError, Composer, ResourceSet};

fn validate(source: &str, what: &str) {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{what} does not parse:\n{}", e.emit_to_string(source)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{what} does not validate:\n{}", e.emit_to_string(source)));
}

#[test]
fn every_library_pass_composes_and_validates() {
    let passes: Vec<_> = pass_names().collect();
    assert!(passes.len() >= 9, "{passes:?}");
    for name in passes {
        validate(&compose_pass(name).unwrap(), name);
    }
}

#[test]
fn every_public_module_composes_alone() {
    for name in module_names() {
        let composer = Composer::new()
            .import(name)
            .shadows(Bindings::new(0, 0))
            .cube_shadows(Bindings::new(1, 0))
            .spot_shadows(Bindings::new(3, 0));
        // The probe kinds conflict with each other, so each gets a composer of its own.
        let composer = match name {
            "dpsm::cube_probe" => composer.cube_probe(Bindings::new(2, 0)),
            _ => composer.paraboloid_probe(Bindings::new(2, 0)),
        };
        let source = composer.compose("").unwrap_or_else(|e| panic!("{name}: {e}"));
        validate(&source, name);
    }
}

/// A fragment entry point calling every lookup the composition has, so the calls validate too.
fn user_module(shadows: bool, cube: bool, probe: bool, view: bool, exact: bool) -> String {
    let mut body = String::from("var c = vec3<f32>(0.0);\n");
    if shadows {
        body += "c += vec3<f32>(dpsm_shadow(0u, world, n, frag.xy) + dpsm_shadow_hard(1u, world, n));\n";
    }
    if cube {
        body += "c += vec3<f32>(dpsm_cube_shadow(0u, world, n, frag.xy) + dpsm_cube_shadow_hard(1u, world, n));\n";
    }
    if probe {
        body += "c += dpsm_probe_radiance(world, reflect(-n, n), 0.3);\n";
    }
    let mut head = String::new();
    if view {
        head += "#import dpsm::probe_view\n@group(3) @binding(9) var<uniform> my_view: DpsmProbeView;\n";
        body += "c += vec3<f32>(dpsm_probe_depth(my_view, world, frag.xy));\n";
    }
    if exact {
        head += "#import dpsm::probe_exact\n";
        body += "let hit = dpsm_probe_exact_hit(my_view, frag.xy, world, world + n, world - n);\nc.x += hit.depth;\n";
    }
    format!(
        "{head}@fragment\nfn fs_user(@builtin(position) frag: vec4<f32>, @location(0) world: vec3<f32>, \
         @location(1) n: vec3<f32>) -> @location(0) vec4<f32> {{\n{body}return vec4<f32>(c, 1.0);\n}}\n"
    )
}

#[test]
fn every_combination_of_lookups_composes_and_validates() {
    let mut count = 0;
    for mask in 0u32..64 {
        let shadows = mask & 1 != 0;
        let cube = mask & 2 != 0;
        let probe = match (mask >> 2) & 3 {
            0 => None,
            1 => Some(ProbeKind::Paraboloid),
            2 => Some(ProbeKind::Cube),
            _ => continue,
        };
        let view = mask & 16 != 0;
        let exact = mask & 32 != 0;
        if exact && !view {
            continue;
        }
        // Two layouts: each set in a group of its own at binding 0, and all three packed into
        // one group after two bindings of the engine's own.
        for packed in [false, true] {
            let at = |i: u32| {
                if packed {
                    Bindings::new(0, 2 + 3 * i)
                } else {
                    Bindings::new(i, 0)
                }
            };
            let mut composer = Composer::new();
            if shadows {
                composer = composer.shadows(at(0));
            }
            if cube {
                composer = composer.cube_shadows(at(1));
            }
            composer = match probe {
                Some(ProbeKind::Paraboloid) => composer.paraboloid_probe(at(2)),
                Some(ProbeKind::Cube) => composer.cube_probe(at(2)),
                None => composer,
            };
            let user = user_module(shadows, cube, probe.is_some(), view, exact);
            let source = composer
                .compose(&user)
                .unwrap_or_else(|e| panic!("mask {mask}: {e}"));
            validate(&source, &format!("combination {mask} (packed {packed})"));
            // Each module once, whatever imports it.
            if shadows || view || probe == Some(ProbeKind::Paraboloid) {
                assert_eq!(source.matches("fn dpsm_project(").count(), 1, "mask {mask}");
            }
            // Both shadow lookups share one copy of the soft-shadow math.
            if shadows || cube {
                assert_eq!(source.matches("fn dpsm_penumbra(").count(), 1, "mask {mask}");
            }
            if shadows {
                let b = at(0);
                let atlas = format!("@group({}) @binding({}) var dpsm_atlas", b.group, b.first_binding);
                assert!(source.contains(&atlas), "mask {mask}: {atlas}");
            }
            if probe.is_some() {
                let b = at(2);
                let tex = format!(
                    "@group({}) @binding({}) var dpsm_probe_texture",
                    b.group,
                    b.first_binding + 1
                );
                assert!(source.contains(&tex), "mask {mask}: {tex}");
            }
            assert!(
                !source.contains("DPSM_SHADOW_")
                    && !source.contains("DPSM_CUBE_B")
                    && !source.contains("DPSM_PROBE_B")
            );
            count += 1;
        }
    }
    assert_eq!(count, 2 * (4 * 3 * 3), "every combination ran");
}

#[test]
fn directives_come_first_and_once() {
    let user = "#import dpsm::probe_view\nenable clip_distances;\nfn f() {}\nenable clip_distances;\n";
    let source = Composer::new().import("dpsm::noise").compose(user).unwrap();
    assert!(
        source.starts_with("enable clip_distances;\n"),
        "{}",
        &source[..80]
    );
    assert_eq!(source.matches("enable clip_distances;").count(), 1);
    assert!(!source.contains("#import"));
    // The library's raster shadow pass brings its own directive.
    let pass = compose_pass("dpsm::pass::shadow").unwrap();
    assert!(pass.starts_with("enable clip_distances;\n"));
}

#[test]
fn what_cannot_compose_is_a_typed_error() {
    let unknown = Composer::new().compose("fn f() {}\n#import dpsm::nothing\n");
    assert_eq!(
        unknown,
        Err(ComposeError::UnknownImport {
            name: "dpsm::nothing".into(),
            line: 2
        })
    );
    // The library's passes are not importable from user code.
    assert!(matches!(
        Composer::new().import("dpsm::pass::shadow").compose(""),
        Err(ComposeError::UnknownImport { .. })
    ));
    assert!(matches!(
        Composer::new().compose("#import dpsm::shadow\n"),
        Err(ComposeError::Unbound {
            set: ResourceSet::Shadows,
            ..
        })
    ));
    assert!(matches!(
        Composer::new()
            .shadows(Bindings::new(1, 0))
            .cube_shadows(Bindings::new(1, 2))
            .compose(""),
        Err(ComposeError::BindingsOverlap { .. })
    ));
    // Adjacent sets in one group, and equal bindings in different groups, are fine.
    Composer::new()
        .shadows(Bindings::new(1, 0))
        .cube_shadows(Bindings::new(1, 3))
        .cube_probe(Bindings::new(2, 0))
        .compose("")
        .unwrap();
    assert!(matches!(
        Composer::new()
            .cube_probe(Bindings::new(1, 0))
            .import("dpsm::paraboloid_probe")
            .compose(""),
        Err(ComposeError::Conflict { .. })
    ));
    assert!(matches!(
        Composer::new()
            .paraboloid_probe(Bindings::new(1, 0))
            .cube_probe(Bindings::new(2, 0))
            .compose(""),
        Err(ComposeError::Conflict { .. })
    ));
    assert!(matches!(
        Composer::new()
            .shadows(Bindings::new(0, u32::MAX - 1))
            .compose(""),
        Err(ComposeError::BindingOverflow { .. })
    ));
    assert!(compose_pass("dpsm::projection").is_err());
}
