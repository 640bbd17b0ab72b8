//! What can go wrong loading or uploading a scene.

use std::path::PathBuf;

/// Errors of scene loading and upload. Every variant names the file (or the built-in scene) and
/// says what to do.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// The file could not be read.
    #[error("{path}: cannot read the file: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The file is not valid glTF JSON or GLB.
    #[error("{path}: not a valid glTF file ({message}); check that it is glTF 2.0 JSON or GLB")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The JSON parses but breaks the glTF schema (a dangling index, a missing field).
    #[error("{path}: the glTF document is invalid: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The validator's findings.
        message: String,
    },
    /// The file requires extensions dpsm does not implement.
    #[error("{path}: requires unsupported glTF extensions: {}; re-export without them", names.join(", "))]
    UnsupportedExtensions {
        /// The file.
        path: PathBuf,
        /// The unsupported names from `extensionsRequired`.
        names: Vec<String>,
    },
    /// A buffer could not be loaded (a missing `.bin`, a bad data URI, no GLB binary chunk).
    #[error("{path}: buffer {buffer} could not be loaded: {message}")]
    Buffer {
        /// The file.
        path: PathBuf,
        /// Buffer index.
        buffer: usize,
        /// What failed.
        message: String,
    },
    /// A buffer is shorter than the file declares.
    #[error("{path}: buffer {buffer} holds {actual} bytes but the file declares {expected}; the .bin is truncated")]
    ShortBuffer {
        /// The file.
        path: PathBuf,
        /// Buffer index.
        buffer: usize,
        /// Declared byte length.
        expected: usize,
        /// Bytes present.
        actual: usize,
    },
    /// An accessor cannot be read as the attribute it is used for.
    #[error("{path}: mesh {mesh} primitive {primitive}: accessor {accessor}: {reason}")]
    Accessor {
        /// The file.
        path: PathBuf,
        /// Mesh index.
        mesh: usize,
        /// Primitive index in the mesh.
        primitive: usize,
        /// Accessor index.
        accessor: usize,
        /// What is wrong.
        reason: String,
    },
    /// A vertex index points past the primitive's vertices.
    #[error(
        "{path}: mesh {mesh} primitive {primitive}: index {index} is out of range for {vertices} vertices"
    )]
    IndexOutOfRange {
        /// The file.
        path: PathBuf,
        /// Mesh index.
        mesh: usize,
        /// Primitive index in the mesh.
        primitive: usize,
        /// The offending index value.
        index: u32,
        /// Vertices the primitive has.
        vertices: usize,
    },
    /// The requested scene does not exist.
    #[error("{path}: scene index {index} requested but the file has {count} scene(s)")]
    SceneIndex {
        /// The file.
        path: PathBuf,
        /// Requested index.
        index: usize,
        /// Scenes in the file.
        count: usize,
    },
    /// Nothing drawable: no meshes, or none with triangles left after dropping bad ones.
    #[error("{path}: no triangles to render ({reason})")]
    NoMeshes {
        /// The file.
        path: PathBuf,
        /// Why, in words.
        reason: String,
    },
    /// The scene's data would exceed a device buffer limit; found before anything is uploaded.
    #[error("{name}: the {what} data needs {bytes} bytes but the device allows {limit} per buffer; simplify or split the scene")]
    TooLarge {
        /// The scene's name (its file, or the built-in scene).
        name: String,
        /// "vertex" or "index".
        what: &'static str,
        /// Bytes needed.
        bytes: u64,
        /// The device's `max_buffer_size`.
        limit: u64,
    },
    /// A texture could not be uploaded.
    #[error("texture {index}: {reason}")]
    Texture {
        /// Index in the scene's textures.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// The scene has alpha-masked objects, whose masks are textures, and it was uploaded with
    /// neither a renderer nor [`super::GpuScene::upload_shadows`].
    #[error(
        "object {object} is alpha-masked: upload the scene with a renderer or GpuScene::upload_shadows, whose textures its shadows read"
    )]
    MaskWithoutRenderer {
        /// The first masked object.
        object: usize,
    },
}
