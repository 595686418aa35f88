//! A generational slot arena: stable [`Handle`]s (index + generation) over reused
//! slots, so a removed object's handle never refers to a later one. The broadphases
//! and the 2D world store their objects in it.

/// A stable handle to an object in a broadphase (or a body in the world): the slot
/// index and a generation, so a removed object's handle never refers to a later one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Handle {
    /// Slot index (reused after removal, with a new generation).
    pub index: u32,
    /// Generation of the slot when the handle was made.
    pub generation: u32,
}

/// Object slots with generations: the storage both broadphases share.
#[derive(Clone, Debug)]
pub(crate) struct Slots<T> {
    pub(crate) items: Vec<Slot<T>>,
    free: Vec<u32>,
    live: usize,
}

#[derive(Clone, Debug)]
pub(crate) struct Slot<T> {
    pub(crate) generation: u32,
    pub(crate) value: Option<T>,
}

impl<T> Default for Slots<T> {
    fn default() -> Self {
        Self {
            items: Vec::new(),
            free: Vec::new(),
            live: 0,
        }
    }
}

impl<T> Slots<T> {
    /// Store `v`; `None` when 2³² − 1 slots are live.
    pub(crate) fn insert(&mut self, v: T) -> Option<Handle> {
        self.live += 1;
        if let Some(i) = self.free.pop() {
            let s = &mut self.items[i as usize];
            s.value = Some(v);
            return Some(Handle {
                index: i,
                generation: s.generation,
            });
        }
        if self.items.len() >= u32::MAX as usize {
            self.live -= 1;
            return None;
        }
        self.items.push(Slot {
            generation: 0,
            value: Some(v),
        });
        Some(Handle {
            index: self.items.len() as u32 - 1,
            generation: 0,
        })
    }

    pub(crate) fn get(&self, h: Handle) -> Option<&T> {
        let s = self.items.get(h.index as usize)?;
        if s.generation == h.generation {
            s.value.as_ref()
        } else {
            None
        }
    }

    pub(crate) fn get_mut(&mut self, h: Handle) -> Option<&mut T> {
        let s = self.items.get_mut(h.index as usize)?;
        if s.generation == h.generation {
            s.value.as_mut()
        } else {
            None
        }
    }

    pub(crate) fn remove(&mut self, h: Handle) -> Option<T> {
        let s = self.items.get_mut(h.index as usize)?;
        if s.generation != h.generation || s.value.is_none() {
            return None;
        }
        s.generation = s.generation.wrapping_add(1);
        self.free.push(h.index);
        self.live -= 1;
        s.value.take()
    }

    pub(crate) fn len(&self) -> usize {
        self.live
    }

    /// The handle of live slot `i`.
    pub(crate) fn handle(&self, i: u32) -> Handle {
        Handle {
            index: i,
            generation: self.items[i as usize].generation,
        }
    }

    /// Live slots in index order.
    pub(crate) fn iter(&self) -> impl Iterator<Item = (u32, &T)> {
        self.items
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.value.as_ref().map(|v| (i as u32, v)))
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        self.items.capacity() * std::mem::size_of::<Slot<T>>() + self.free.capacity() * 4
    }
}
