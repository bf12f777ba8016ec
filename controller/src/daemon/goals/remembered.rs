//! The newest keys seen, each with a value, in memory allocated once: two generations of
//! at most `half` keys; when the newer is full, the older is forgotten (cleared, keeping
//! its memory) and becomes the newer. So at least the `half` newest keys are remembered,
//! at most twice as many, and no insertion allocates or rehashes.

use std::collections::HashMap;
use std::hash::Hash;

/// Keys remembered with their values (see the module).
pub struct Remembered<K, V> {
    newer: HashMap<K, V>,
    older: HashMap<K, V>,
    half: usize,
}

impl<K: Hash + Eq + Copy, V: Copy> Remembered<K, V> {
    /// Remembering at least the `half` newest keys (allocates both generations now).
    #[must_use]
    pub fn new(half: usize) -> Self {
        Self {
            newer: HashMap::with_capacity(half),
            older: HashMap::with_capacity(half),
            half: half.max(1),
        }
    }

    /// The value of `key`, if it is remembered.
    #[must_use]
    pub fn get(&self, key: &K) -> Option<V> {
        self.newer.get(key).or_else(|| self.older.get(key)).copied()
    }

    /// Remembers `key` with `value` (as the newest); returns the value it had.
    pub fn insert(&mut self, key: K, value: V) -> Option<V> {
        let before = self.get(&key);
        if self.newer.len() >= self.half && !self.newer.contains_key(&key) {
            self.older.clear();
            std::mem::swap(&mut self.newer, &mut self.older);
        }
        self.newer.insert(key, value);
        before
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_newest_half_are_always_remembered_and_memory_is_not_reallocated() {
        let mut r = Remembered::new(4);
        let capacity = (r.newer.capacity(), r.older.capacity());
        for k in 0..100_u64 {
            assert_eq!(r.insert(k, k * 10), None);
            for recent in k.saturating_sub(3)..=k {
                assert_eq!(r.get(&recent), Some(recent * 10), "{recent} after {k}");
            }
            // Never more than twice `half`: the oldest are forgotten.
            assert!((0..=k).filter(|o| r.get(o).is_some()).count() <= 8);
        }
        assert_eq!(r.get(&0), None);
        // Updating a remembered key returns its value and keeps the rest.
        assert_eq!(r.insert(99, 1), Some(990));
        assert_eq!(r.get(&98), Some(980));
        // A key of the older generation seen again is the newest once more.
        let old = (0..100).find(|k| r.older.contains_key(k)).unwrap();
        assert_eq!(r.insert(old, 7), Some(old * 10));
        assert_eq!(r.get(&old), Some(7));
        assert_eq!((r.newer.capacity(), r.older.capacity()), capacity);
    }
}
