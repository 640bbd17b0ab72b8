//! Light handles that outlive their light safely: each slot counts its generations, a
//! [`LightId`] names a slot and the generation it was handed out in, and removing a light
//! starts the slot's next generation, so a handle kept past `remove_light` names no light
//! (an error) rather than whichever light takes the slot next. Shared by the paraboloid maps
//! and the cube baseline, which hand out the same kind of handle.

/// The handle of a registered light. Its `index()` is the light's slot in the light buffer,
/// the `light_index` argument of the WGSL sampling functions; it also carries the slot's
/// generation, so a handle kept after its light was removed is an error
/// ([`crate::ShadowError::UnknownLight`]) rather than a name for the next light in that slot. Both
/// [`crate::ShadowMaps`] and [`crate::CubeShadowMaps`] hand them out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LightId {
    index: u32,
    generation: u32,
}

impl LightId {
    pub(crate) fn new(index: u32, generation: u32) -> Self {
        Self { index, generation }
    }

    /// The slot index, as the WGSL functions take it.
    pub fn index(self) -> u32 {
        self.index
    }

    /// How many lights held the slot before this one.
    pub fn generation(self) -> u32 {
        self.generation
    }
}

/// The generation of every slot.
pub(crate) struct Generations(Vec<u32>);

impl Generations {
    pub(crate) fn new(slots: u32) -> Self {
        Self(vec![0; slots as usize])
    }

    /// The handle of slot `index` in its current generation.
    pub(crate) fn id(&self, index: usize) -> LightId {
        LightId::new(index as u32, self.0[index])
    }

    /// The slot `id` names, if `id` is of its current generation.
    pub(crate) fn slot(&self, id: LightId) -> Option<usize> {
        let index = id.index() as usize;
        (self.0.get(index) == Some(&id.generation())).then_some(index)
    }

    /// Ends the current generation of slot `index` (its light was removed).
    pub(crate) fn retire(&mut self, index: usize) {
        self.0[index] = self.0[index].wrapping_add(1);
    }
}
