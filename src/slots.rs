//! Light handles that outlive their light safely: each slot counts its generations, a
//! [`LightId`] names a slot and the generation it was handed out in, and removing a light
//! starts the slot's next generation, so a handle kept past `remove_light` names no light
//! (an error) rather than whichever light takes the slot next. Shared by the paraboloid maps
//! and the cube baseline, which hand out the same kind of handle.

use crate::shadow::LightId;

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
