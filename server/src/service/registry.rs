//! A store of live objects by id, with a size limit and idle eviction. The service keeps two:
//! instances and server-side snapshots; one piece of code serves both.
//!
//! Ids start at 1 and are never reused while the server runs, so a stale id is always
//! NOT_FOUND rather than someone else's object. Values are `Arc`s: a request holds its own
//! reference while it works, and an object with such a reference is in use and never evicted.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

struct Entry<T> {
    value: Arc<T>,
    last_used: Instant,
}

/// Objects by id, at most `limit` of them.
pub struct Registry<T> {
    entries: Mutex<HashMap<u64, Entry<T>>>,
    next_id: Mutex<u64>,
    limit: usize,
}

/// The registry is full.
#[derive(Debug)]
pub struct Full;

impl<T> Registry<T> {
    /// An empty registry that holds at most `limit` objects.
    pub fn new(limit: usize) -> Registry<T> {
        Registry {
            entries: Mutex::new(HashMap::new()),
            next_id: Mutex::new(1),
            limit,
        }
    }

    fn lock(&self) -> MutexGuard<'_, HashMap<u64, Entry<T>>> {
        // No code panics while holding the lock, but a poisoned map is still consistent.
        self.entries
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Adds an object and returns its new id.
    pub fn insert(&self, value: T) -> Result<u64, Full> {
        let mut entries = self.lock();
        if entries.len() >= self.limit {
            return Err(Full);
        }
        let id = {
            let mut next = self.next_id.lock().unwrap_or_else(|p| p.into_inner());
            let id = *next;
            *next += 1;
            id
        };
        entries.insert(
            id,
            Entry {
                value: Arc::new(value),
                last_used: Instant::now(),
            },
        );
        Ok(id)
    }

    /// The object with this id, marked as used now.
    pub fn get(&self, id: u64) -> Option<Arc<T>> {
        let mut entries = self.lock();
        let entry = entries.get_mut(&id)?;
        entry.last_used = Instant::now();
        Some(entry.value.clone())
    }

    /// Removes an object; false when there was none.
    pub fn remove(&self, id: u64) -> bool {
        self.lock().remove(&id).is_some()
    }

    /// How many objects are live.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// The limit.
    pub fn limit(&self) -> usize {
        self.limit
    }

    /// Removes every object unused for longer than `ttl` that no request holds; returns their ids.
    pub fn evict_idle(&self, ttl: Duration) -> Vec<u64> {
        let now = Instant::now();
        let mut entries = self.lock();
        let idle: Vec<u64> = entries
            .iter()
            .filter(|(_, e)| {
                now.duration_since(e.last_used) > ttl && Arc::strong_count(&e.value) == 1
            })
            .map(|(&id, _)| id)
            .collect();
        for id in &idle {
            entries.remove(id);
        }
        idle
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_never_reused_and_the_limit_holds() {
        let r = Registry::new(2);
        let a = r.insert("a").unwrap();
        let b = r.insert("b").unwrap();
        assert!(r.insert("c").is_err());
        assert!(r.remove(a));
        assert!(!r.remove(a));
        let c = r.insert("c").unwrap();
        assert!(c > b && b > a && a >= 1);
        assert_eq!(r.get(a), None);
        assert_eq!(*r.get(c).unwrap(), "c");
        assert_eq!(r.len(), 2);
    }

    #[test]
    fn eviction_skips_recent_and_held_objects() {
        let r = Registry::new(8);
        let idle = r.insert(1).unwrap();
        let held_id = r.insert(2).unwrap();
        let held = r.get(held_id).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        let fresh = r.insert(3).unwrap();
        assert_eq!(r.evict_idle(Duration::from_millis(20)), vec![idle]);
        assert!(r.get(fresh).is_some());
        drop(held);
        std::thread::sleep(Duration::from_millis(30));
        let mut evicted = r.evict_idle(Duration::from_millis(20));
        evicted.sort();
        assert_eq!(evicted, vec![held_id, fresh]);
        assert_eq!(r.len(), 0);
    }
}
