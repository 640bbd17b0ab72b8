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

/// Items in slots with generations: the light table of the baselines ([`crate::CubeShadowMaps`],
/// [`crate::SpotShadowMaps`]), which hand out a [`LightId`] per item.
pub(crate) struct Slots<T> {
    items: Vec<Option<T>>,
    generations: Generations,
}

impl<T> Slots<T> {
    /// `slots` empty slots.
    pub(crate) fn new(slots: u32) -> Self {
        Self {
            items: (0..slots).map(|_| None).collect(),
            generations: Generations::new(slots),
        }
    }

    /// Puts `item` in the first free slot: its handle and slot index, `None` when every slot
    /// is taken (nothing changes then).
    pub(crate) fn insert(&mut self, item: T) -> Option<(LightId, usize)> {
        let index = self.items.iter().position(Option::is_none)?;
        self.items[index] = Some(item);
        Some((self.generations.id(index), index))
    }

    /// The slot of the live item `id` names.
    pub(crate) fn index(&self, id: LightId) -> Option<usize> {
        self.generations.slot(id).filter(|&i| self.items[i].is_some())
    }

    /// The live item `id` names.
    pub(crate) fn get(&self, id: LightId) -> Option<&T> {
        self.items[self.index(id)?].as_ref()
    }

    /// The item in slot `index` (`None` for a free slot).
    pub(crate) fn at(&self, index: usize) -> Option<&T> {
        self.items.get(index)?.as_ref()
    }

    /// Replaces the item in the live slot `index`.
    pub(crate) fn set(&mut self, index: usize, item: T) {
        self.items[index] = Some(item);
    }

    /// Frees the slot of the item `id` names and starts its next generation: its index, or
    /// `None` for a handle that names no live item.
    pub(crate) fn remove(&mut self, id: LightId) -> Option<usize> {
        let index = self.index(id)?;
        self.items[index] = None;
        self.generations.retire(index);
        Some(index)
    }

    /// Every slot in order, `None` for the free ones.
    pub(crate) fn iter(&self) -> impl Iterator<Item = Option<&T>> {
        self.items.iter().map(Option::as_ref)
    }
}

#[cfg(test)]
mod tests {
    use super::Slots;

    #[test]
    fn slots_fill_in_order_and_stale_handles_name_nothing() {
        let mut s = Slots::new(2);
        let (a, ia) = s.insert('a').unwrap();
        let (b, ib) = s.insert('b').unwrap();
        assert_eq!((ia, ib), (0, 1));
        assert!(s.insert('c').is_none(), "full");
        assert_eq!(s.remove(a), Some(0));
        assert_eq!((s.get(a), s.index(a)), (None, None));
        assert_eq!(s.remove(a), None, "removed twice");
        let (c, ic) = s.insert('c').unwrap();
        assert_eq!((ic, c.generation()), (0, 1));
        assert_ne!(a, c, "the slot's next light gets a new handle");
        s.set(ib, 'B');
        assert_eq!(s.iter().collect::<Vec<_>>(), vec![Some(&'c'), Some(&'B')]);
        assert_eq!((s.get(b), s.at(1), s.at(9)), (Some(&'B'), Some(&'B'), None));
    }
}
