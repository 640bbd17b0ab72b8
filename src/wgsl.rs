//! Composing dpsm's WGSL into an engine's shader.
//!
//! Every dpsm shader file is a module with a name (`dpsm::shadow`, `dpsm::projection`, ...)
//! that says what it needs with `#import dpsm::NAME` lines at its top. A [`Composer`] resolves
//! the imports of a user's module (its own `#import` lines and the modules asked for by
//! [`Composer::shadows`], [`Composer::cube_shadows`], [`Composer::spot_shadows`],
//! [`Composer::paraboloid_probe`] or [`Composer::cube_probe`], and [`Composer::import`]), places each module once, in dependency
//! order, lifts every global directive (`enable`, `requires`) to the top once, and binds each
//! resource set at the group and first binding the caller chose:
//!
//! ```
//! use dpsm::wgsl::{Bindings, Composer};
//! let user = "
//! #import dpsm::noise
//! @fragment
//! fn fs_main(@builtin(position) frag: vec4<f32>, @location(0) world: vec3<f32>,
//!            @location(1) normal: vec3<f32>) -> @location(0) vec4<f32> {
//!     let lit = dpsm_shadow(0u, world, normal, frag.xy);
//!     return vec4<f32>(vec3<f32>(lit), 1.0);
//! }";
//! // The shadow atlas joins the engine's own group 1, after its bindings 0 and 1.
//! let source = Composer::new().shadows(Bindings::new(1, 2)).compose(user)?;
//! assert!(source.contains("@group(1) @binding(2) var dpsm_atlas"));
//! # Ok::<(), dpsm::wgsl::ComposeError>(())
//! ```
//!
//! Bind the matching resources with [`crate::ShadowMaps::layout_entries`] and
//! [`crate::ShadowMaps::bind_group_entries`] (likewise for the cube baseline and the
//! probes), or, with `first_binding` 0, the ready bind groups those types hold.
//!
//! Why a composer of dpsm's own rather than naga_oil or WESL: see `docs/design.md` (WGSL
//! modules). In short, the needs are small, either tool would bring another shader toolchain
//! into every engine's build, and the output here is plain WGSL that those tools can take in.
//! `tests/wgsl_modules.rs` validates every composition with naga.

use std::collections::HashSet;

/// A binding set: which dpsm resources a module binds, three bindings each.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ResourceSet {
    /// The paraboloid shadow atlas: the depth texture, the comparison sampler, the lights
    /// (`dpsm::shadow`).
    Shadows,
    /// The cube baseline: the depth cube array, the comparison sampler, the lights
    /// (`dpsm::cube_shadow`).
    CubeShadows,
    /// The perspective spot baseline: the depth 2D array (a layer per light), the comparison
    /// sampler, the lights (`dpsm::spot_shadow`).
    SpotShadows,
    /// A reflection probe: its uniform, its texture, its sampler (`dpsm::paraboloid_probe`,
    /// `dpsm::cube_probe`).
    Probe,
}

impl ResourceSet {
    /// How many consecutive bindings the set takes.
    pub const BINDINGS: u32 = 3;

    fn placeholder(self) -> &'static str {
        match self {
            ResourceSet::Shadows => "DPSM_SHADOW",
            ResourceSet::CubeShadows => "DPSM_CUBE",
            ResourceSet::SpotShadows => "DPSM_SPOT",
            ResourceSet::Probe => "DPSM_PROBE",
        }
    }
}

/// Where a binding set sits in the caller's pipeline layout: bind group `group`, bindings
/// `first_binding .. first_binding + 3`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Bindings {
    /// The bind group index.
    pub group: u32,
    /// The first of the set's three consecutive bindings.
    pub first_binding: u32,
}

impl Bindings {
    /// Bind group `group`, bindings from `first_binding`.
    pub const fn new(group: u32, first_binding: u32) -> Self {
        Self { group, first_binding }
    }
}

/// What [`Composer::compose`] rejects.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ComposeError {
    /// An `#import` names no dpsm module (see [`module_names`] for the public ones).
    #[error("unknown WGSL import `{name}` (line {line}); the dpsm modules are {}", module_names().collect::<Vec<_>>().join(", "))]
    UnknownImport {
        /// The name after `#import`.
        name: String,
        /// 1-based line of the user's source (0: asked for through the composer's methods).
        line: usize,
    },
    /// A module that binds resources was imported without saying where they go.
    #[error("`{module}` binds {set:?} resources: give them a group and binding with Composer::{}", match set { ResourceSet::Shadows => "shadows", ResourceSet::CubeShadows => "cube_shadows", ResourceSet::SpotShadows => "spot_shadows", ResourceSet::Probe => "paraboloid_probe or Composer::cube_probe" })]
    Unbound {
        /// The module.
        module: &'static str,
        /// Its binding set.
        set: ResourceSet,
    },
    /// Two binding sets share a binding.
    #[error(
        "{a:?} at {ab:?} and {b:?} at {bb:?} overlap (each takes {} bindings)",
        ResourceSet::BINDINGS
    )]
    BindingsOverlap {
        /// The first set.
        a: ResourceSet,
        /// Where it was put.
        ab: Bindings,
        /// The second set.
        b: ResourceSet,
        /// Where it was put.
        bb: Bindings,
    },
    /// Two modules define the same functions (the two probe kinds).
    #[error("`{a}` and `{b}` define the same functions; import one of them")]
    Conflict {
        /// One module.
        a: &'static str,
        /// The other.
        b: &'static str,
    },
    /// A binding past `u32::MAX`.
    #[error("binding {first_binding} + {} does not fit a u32", ResourceSet::BINDINGS)]
    BindingOverflow {
        /// The first binding asked for.
        first_binding: u32,
    },
}

struct Module {
    name: &'static str,
    source: &'static str,
    /// Importable by users; the rest are the library's own passes and their parts.
    public: bool,
    binds: Option<ResourceSet>,
}

const fn module(
    name: &'static str,
    source: &'static str,
    public: bool,
    binds: Option<ResourceSet>,
) -> Module {
    Module {
        name,
        source,
        public,
        binds,
    }
}

const MODULES: &[Module] = &[
    module(
        "dpsm::projection",
        include_str!("../shaders/projection.wgsl"),
        true,
        None,
    ),
    module("dpsm::noise", include_str!("../shaders/noise.wgsl"), true, None),
    module("dpsm::pcss", include_str!("../shaders/pcss.wgsl"), false, None),
    module(
        "dpsm::shadow",
        include_str!("../shaders/shadow.wgsl"),
        true,
        Some(ResourceSet::Shadows),
    ),
    module(
        "dpsm::cube_shadow",
        include_str!("../shaders/cube_shadow.wgsl"),
        true,
        Some(ResourceSet::CubeShadows),
    ),
    module(
        "dpsm::spot_map",
        include_str!("../shaders/spot_map.wgsl"),
        true,
        None,
    ),
    module(
        "dpsm::spot_shadow",
        include_str!("../shaders/spot_shadow.wgsl"),
        true,
        Some(ResourceSet::SpotShadows),
    ),
    module(
        "dpsm::probe_common",
        include_str!("../shaders/probe_common.wgsl"),
        true,
        None,
    ),
    module(
        "dpsm::paraboloid_probe",
        include_str!("../shaders/paraboloid_probe.wgsl"),
        true,
        Some(ResourceSet::Probe),
    ),
    module(
        "dpsm::cube_probe",
        include_str!("../shaders/cube_probe.wgsl"),
        true,
        Some(ResourceSet::Probe),
    ),
    module(
        "dpsm::probe_view",
        include_str!("../shaders/probe_view.wgsl"),
        true,
        None,
    ),
    module(
        "dpsm::probe_exact",
        include_str!("../shaders/probe_exact.wgsl"),
        true,
        None,
    ),
    module(
        "dpsm::paraboloid_raster",
        include_str!("../shaders/paraboloid_raster.wgsl"),
        true,
        None,
    ),
    module(
        "dpsm::cube_face",
        include_str!("../shaders/cube_face.wgsl"),
        true,
        None,
    ),
    module(
        "dpsm::exact_coverage",
        include_str!("../shaders/exact_coverage.wgsl"),
        true,
        None,
    ),
    module(
        "dpsm::caster",
        include_str!("../shaders/caster.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::hemisphere_params",
        include_str!("../shaders/hemisphere_params.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::vertex_pull",
        include_str!("../shaders/vertex_pull.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::shadow",
        include_str!("../shaders/pass/shadow.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::shadow_instanced",
        include_str!("../shaders/pass/shadow_instanced.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::exact_setup",
        include_str!("../shaders/pass/exact_setup.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::exact_resolve",
        include_str!("../shaders/pass/exact_resolve.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::shadow_exact",
        include_str!("../shaders/pass/shadow_exact.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::cube",
        include_str!("../shaders/pass/cube.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::cube_face",
        include_str!("../shaders/pass/cube_face.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::cube_multiview",
        include_str!("../shaders/pass/cube_multiview.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::spot_map",
        include_str!("../shaders/pass/spot_map.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::prefilter",
        include_str!("../shaders/pass/prefilter.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::tile_clear",
        include_str!("../shaders/pass/tile_clear.wgsl"),
        false,
        None,
    ),
    module(
        "dpsm::pass::gpu_cull",
        include_str!("../shaders/pass/gpu_cull.wgsl"),
        false,
        None,
    ),
];

/// The modules a user may `#import`, in the library's order.
pub fn module_names() -> impl Iterator<Item = &'static str> {
    MODULES.iter().filter(|m| m.public).map(|m| m.name)
}

/// The library's own passes, by module name: every one of them composes, and a test validates
/// each with naga.
pub fn pass_names() -> impl Iterator<Item = &'static str> {
    MODULES
        .iter()
        .filter(|m| m.name.starts_with("dpsm::pass::"))
        .map(|m| m.name)
}

fn find(name: &str, public_only: bool) -> Option<&'static Module> {
    MODULES
        .iter()
        .find(|m| m.name == name && (m.public || !public_only))
}

/// `Some(name)` for an `#import NAME` line.
fn import_of(line: &str) -> Option<&str> {
    let rest = line.trim_start().strip_prefix("#import")?;
    rest.starts_with(char::is_whitespace)
        .then(|| rest.trim().trim_end_matches(';').trim())
}

/// A global directive (`enable ...;`, `requires ...;`): WGSL wants them before any declaration.
fn is_directive(line: &str) -> bool {
    let t = line.trim_start();
    (t.starts_with("enable ") || t.starts_with("requires ")) && t.trim_end().ends_with(';')
}

/// Builds one WGSL module from dpsm's modules and the caller's source.
#[derive(Clone, Debug, Default)]
pub struct Composer {
    imports: Vec<String>,
    shadows: Option<Bindings>,
    cube_shadows: Option<Bindings>,
    spot_shadows: Option<Bindings>,
    probe: Option<Bindings>,
}

impl Composer {
    /// A composer with nothing asked for yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Imports `dpsm::shadow` (`dpsm_shadow`, `dpsm_shadow_pcf`, `dpsm_shadow_hard`) with the
    /// atlas, its sampler and the lights at `bindings` (in that order).
    pub fn shadows(mut self, bindings: Bindings) -> Self {
        self.shadows = Some(bindings);
        self.import("dpsm::shadow")
    }

    /// Imports `dpsm::cube_shadow` (`dpsm_cube_shadow`, `dpsm_cube_shadow_pcf`,
    /// `dpsm_cube_shadow_hard`) with the cube array, its sampler and the lights at `bindings`.
    pub fn cube_shadows(mut self, bindings: Bindings) -> Self {
        self.cube_shadows = Some(bindings);
        self.import("dpsm::cube_shadow")
    }

    /// Imports `dpsm::spot_shadow` (`dpsm_spot_shadow`, `dpsm_spot_shadow_pcf`,
    /// `dpsm_spot_shadow_hard`), the lookups of the perspective spot baseline
    /// ([`crate::SpotShadowMaps`]), with its map array, its sampler and the lights at
    /// `bindings` (in that order).
    pub fn spot_shadows(mut self, bindings: Bindings) -> Self {
        self.spot_shadows = Some(bindings);
        self.import("dpsm::spot_shadow")
    }

    /// Imports `dpsm::paraboloid_probe`, the sampling of a paraboloid reflection probe
    /// (`dpsm_probe_radiance`), with its uniform, texture and sampler at `bindings` (in that
    /// order). A composition takes one probe kind: with [`Composer::cube_probe`] too,
    /// [`Composer::compose`] fails with [`ComposeError::Conflict`].
    pub fn paraboloid_probe(mut self, bindings: Bindings) -> Self {
        self.probe = Some(bindings);
        self.import("dpsm::paraboloid_probe")
    }

    /// Imports `dpsm::cube_probe`, the sampling of a cube reflection probe (the same
    /// `dpsm_probe_radiance`), with its uniform, texture and sampler at `bindings` (in that
    /// order). A composition takes one probe kind: with [`Composer::paraboloid_probe`] too,
    /// [`Composer::compose`] fails with [`ComposeError::Conflict`].
    pub fn cube_probe(mut self, bindings: Bindings) -> Self {
        self.probe = Some(bindings);
        self.import("dpsm::cube_probe")
    }

    /// Imports the module `name` (one of [`module_names`]), as an `#import` line would.
    pub fn import(mut self, name: &str) -> Self {
        if !self.imports.iter().any(|i| i == name) {
            self.imports.push(name.to_owned());
        }
        self
    }

    /// One WGSL module: the global directives of every part once, then the dpsm modules that
    /// `user` and this composer import (each once, dependencies first, bound where asked),
    /// then `user` without its `#import` and directive lines.
    ///
    /// # Errors
    /// [`ComposeError`] for an unknown import, a binding set without a place, overlapping or
    /// overflowing bindings, or both probe kinds.
    pub fn compose(&self, user: &str) -> Result<String, ComposeError> {
        let mut roots: Vec<(String, usize)> = self.imports.iter().map(|i| (i.clone(), 0)).collect();
        for (i, line) in user.lines().enumerate() {
            if let Some(name) = import_of(line) {
                roots.push((name.to_owned(), i + 1));
            }
        }
        let mut order = Vec::new();
        for (name, line) in &roots {
            let m = find(name, true).ok_or_else(|| ComposeError::UnknownImport {
                name: name.clone(),
                line: *line,
            })?;
            visit(m, &mut order, &mut Vec::new())?;
        }
        self.check(&order)?;
        Ok(assemble(&order, user, |set| self.bindings(set)))
    }

    fn bindings(&self, set: ResourceSet) -> Option<Bindings> {
        match set {
            ResourceSet::Shadows => self.shadows,
            ResourceSet::CubeShadows => self.cube_shadows,
            ResourceSet::SpotShadows => self.spot_shadows,
            ResourceSet::Probe => self.probe,
        }
    }

    fn check(&self, order: &[&'static Module]) -> Result<(), ComposeError> {
        let names: HashSet<&str> = order.iter().map(|m| m.name).collect();
        if names.contains("dpsm::paraboloid_probe") && names.contains("dpsm::cube_probe") {
            return Err(ComposeError::Conflict {
                a: "dpsm::paraboloid_probe",
                b: "dpsm::cube_probe",
            });
        }
        let mut used: Vec<(ResourceSet, Bindings)> = Vec::new();
        for m in order {
            let Some(set) = m.binds else { continue };
            let b = self
                .bindings(set)
                .ok_or(ComposeError::Unbound { module: m.name, set })?;
            if b.first_binding.checked_add(ResourceSet::BINDINGS).is_none() {
                return Err(ComposeError::BindingOverflow {
                    first_binding: b.first_binding,
                });
            }
            if used.iter().any(|(s, _)| *s == set) {
                continue;
            }
            for &(s, sb) in &used {
                let apart = sb.first_binding + ResourceSet::BINDINGS <= b.first_binding
                    || b.first_binding + ResourceSet::BINDINGS <= sb.first_binding;
                if sb.group == b.group && !apart {
                    return Err(ComposeError::BindingsOverlap {
                        a: s,
                        ab: sb,
                        b: set,
                        bb: b,
                    });
                }
            }
            used.push((set, b));
        }
        Ok(())
    }
}

/// Depth-first: a module after everything it imports. `path` catches cycles among the
/// library's modules (a bug the tests would show first).
fn visit(
    m: &'static Module,
    order: &mut Vec<&'static Module>,
    path: &mut Vec<&'static str>,
) -> Result<(), ComposeError> {
    if order.iter().any(|o| o.name == m.name) || path.contains(&m.name) {
        return Ok(());
    }
    path.push(m.name);
    for name in m.source.lines().filter_map(import_of) {
        let dep = find(name, false).ok_or_else(|| ComposeError::UnknownImport {
            name: name.to_owned(),
            line: 0,
        })?;
        visit(dep, order, path)?;
    }
    path.pop();
    order.push(m);
    Ok(())
}

fn assemble(
    order: &[&'static Module],
    user: &str,
    bindings: impl Fn(ResourceSet) -> Option<Bindings>,
) -> String {
    let mut directives: Vec<&str> = Vec::new();
    let sources = order.iter().map(|m| m.source).chain(std::iter::once(user));
    for line in sources.flat_map(str::lines) {
        let t = line.trim();
        if is_directive(t) && !directives.contains(&t) {
            directives.push(t);
        }
    }
    let mut out = String::new();
    for d in &directives {
        out.push_str(d);
        out.push('\n');
    }
    let body = |source: &str| -> String {
        source
            .lines()
            .filter(|l| import_of(l).is_none() && !is_directive(l))
            .flat_map(|l| [l, "\n"])
            .collect()
    };
    for m in order {
        out.push_str("\n// ---- ");
        out.push_str(m.name);
        out.push_str(" ----\n");
        let mut text = body(m.source);
        if let Some(b) = m.binds.and_then(&bindings) {
            let p = m.binds.map_or("", ResourceSet::placeholder);
            for i in (0..ResourceSet::BINDINGS).rev() {
                text = text.replace(&format!("{p}_BINDING{i}"), &(b.first_binding + i).to_string());
            }
            text = text.replace(&format!("{p}_GROUP"), &b.group.to_string());
        }
        out.push_str(&text);
    }
    out.push_str("\n// ---- user ----\n");
    out.push_str(&body(user));
    out
}

/// The library's own pass `name` (one of [`pass_names`]) composed with its imports.
///
/// # Errors
/// [`ComposeError::UnknownImport`] when `name` is not a pass.
pub fn compose_pass(name: &str) -> Result<String, ComposeError> {
    let m = find(name, false)
        .filter(|m| m.name.starts_with("dpsm::pass::"))
        .ok_or_else(|| ComposeError::UnknownImport {
            name: name.to_owned(),
            line: 0,
        })?;
    let mut order = Vec::new();
    visit(m, &mut order, &mut Vec::new())?;
    Ok(assemble(&order, "", |_| None))
}

/// [`compose_pass`] for the library's own pipelines, whose names are constants that
/// `tests/wgsl_modules.rs` composes and validates.
pub(crate) fn pass(name: &str) -> String {
    compose_pass(name).unwrap_or_else(|e| unreachable!("dpsm's own pass {name}: {e}"))
}
