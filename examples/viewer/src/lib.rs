//! # dpsm-viewer: the interactive viewer of dpsm's shadows
//!
//! The `viewer` program (`src/main.rs`) is a window around these modules; the tests
//! (`tests/viewer_world.rs`) drive [`world`] on a headless device, with no window:
//! - [`world`]: the scene on the GPU, its lights, the shadow method and the systems they feed;
//! - [`camera`]: the fly camera;
//! - [`panel`]: the side panel (egui), which edits the world;
//! - [`passes`]: the viewer's own GPU passes (atlas overlay, heat map, blit).

pub mod camera;
pub mod panel;
pub mod passes;
pub mod world;
