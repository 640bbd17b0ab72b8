//! # dpsm-bench: the test bench of dpsm
//!
//! What the examples, tests and benchmarks use around the library, as a client of its public
//! API only (this crate is not published):
//! - [`scene`]: the built-in scenes and glTF loading, and the casters they hand dpsm;
//! - [`lighting`]: a forward renderer that shades with N point lights through dpsm's WGSL;
//! - [`raytrace`]: the CPU ray-traced ground truth (a BVH, rays on every core);
//! - [`accuracy`]: the G-buffer, per-pixel shadow tests and the accuracy metrics;
//! - [`gpu`]: a headless device, readbacks and timestamps;
//! - [`cli`]: the flag parsing and `main` of the programs in `benches/examples/` and the viewer.

pub mod accuracy;
pub mod assets;
pub mod cli;
pub mod gpu;
pub mod lighting;
pub mod raytrace;
pub mod scene;
