//! The hold ring: frames waiting for their release time, preallocated at port creation.

/// One held frame.
#[derive(Debug)]
struct Slot {
    used: bool,
    bytes: Vec<u8>,
    /// Length reported to the receiver (the backend's full length of an untouched frame).
    full_len: usize,
    release_at: u64,
    order: u64,
    /// `reorder`: later frames still to overtake this one (0: released by time only).
    wait_frames: u32,
}

/// Fixed-capacity set of held frames, released in (release time, insertion order). Linear
/// scans: capacities are small (default 64) and the ring is usually nearly empty.
#[derive(Debug)]
pub(crate) struct HoldRing {
    slots: Vec<Slot>,
    used: usize,
    waiting: usize,
    next_order: u64,
    /// Release time of the last in-order frame (`keep_order`).
    pub last_release: u64,
}

impl HoldRing {
    pub fn new(capacity: usize, max_len: usize) -> HoldRing {
        HoldRing {
            slots: (0..capacity.max(1))
                .map(|_| Slot {
                    used: false,
                    bytes: Vec::with_capacity(max_len),
                    full_len: 0,
                    release_at: 0,
                    order: 0,
                    wait_frames: 0,
                })
                .collect(),
            used: 0,
            waiting: 0,
            next_order: 0,
            last_release: 0,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.used == 0
    }

    /// Frames held.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.used
    }

    /// Whether a `reorder` frame is being held back.
    pub fn has_waiting(&self) -> bool {
        self.waiting > 0
    }

    /// Stores a frame; `false` if the ring is full. Copies within preallocated capacity only
    /// (frames are at most `max_len`, checked by the caller).
    pub fn insert(
        &mut self,
        bytes: &[u8],
        full_len: usize,
        release_at: u64,
        wait_frames: u32,
    ) -> bool {
        if wait_frames == 0 && self.waiting > 0 {
            // An in-order frame overtakes the held-back ones; the last overtaker takes them out
            // right behind it.
            let order_after = self.next_order + 1;
            let mut released = 0;
            for s in self
                .slots
                .iter_mut()
                .filter(|s| s.used && s.wait_frames > 0)
            {
                s.wait_frames -= 1;
                if s.wait_frames == 0 {
                    s.release_at = release_at;
                    s.order = order_after;
                    released += 1;
                }
            }
            self.waiting -= released;
            // leave room for the orders just handed out
            if released > 0 {
                let order = self.next_order;
                self.next_order += 2;
                return self.store(bytes, full_len, release_at, order, 0);
            }
        }
        let order = self.next_order;
        self.next_order += 1;
        self.store(bytes, full_len, release_at, order, wait_frames)
    }

    fn store(
        &mut self,
        bytes: &[u8],
        full_len: usize,
        release_at: u64,
        order: u64,
        wait: u32,
    ) -> bool {
        let Some(s) = self.slots.iter_mut().find(|s| !s.used) else {
            return false;
        };
        s.used = true;
        s.bytes.clear();
        let keep = bytes.len().min(s.bytes.capacity());
        s.bytes.extend_from_slice(&bytes[..keep]);
        s.full_len = full_len;
        s.release_at = release_at;
        s.order = order;
        s.wait_frames = wait;
        self.used += 1;
        if wait > 0 {
            self.waiting += 1;
        }
        true
    }

    /// The slot to release next, if one is due at `now`.
    pub fn next_due(&self, now: u64) -> Option<usize> {
        if self.used == 0 {
            return None;
        }
        self.slots
            .iter()
            .enumerate()
            .filter(|(_, s)| s.used && s.release_at <= now)
            .min_by_key(|(_, s)| (s.release_at, s.order))
            .map(|(i, _)| i)
    }

    /// Earliest release time of any held frame.
    pub fn next_release(&self) -> Option<u64> {
        if self.used == 0 {
            return None;
        }
        self.slots
            .iter()
            .filter(|s| s.used)
            .map(|s| s.release_at)
            .min()
    }

    /// The bytes and reported length of slot `i`.
    pub fn get(&self, i: usize) -> (&[u8], usize) {
        let s = &self.slots[i];
        (&s.bytes, s.full_len)
    }

    pub fn remove(&mut self, i: usize) {
        let s = &mut self.slots[i];
        if s.used {
            s.used = false;
            self.used -= 1;
            if s.wait_frames > 0 {
                s.wait_frames = 0;
                self.waiting -= 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drain(r: &mut HoldRing, now: u64) -> Vec<u8> {
        let mut out = Vec::new();
        while let Some(i) = r.next_due(now) {
            out.push(r.get(i).0[0]);
            r.remove(i);
        }
        out
    }

    #[test]
    fn releases_by_time_then_insertion_order() {
        let mut r = HoldRing::new(4, 8);
        assert!(r.insert(&[1], 1, 30, 0));
        assert!(r.insert(&[2], 1, 10, 0));
        assert!(r.insert(&[3], 1, 10, 0));
        assert!(r.insert(&[4], 1, 20, 0));
        assert!(!r.insert(&[5], 1, 0, 0), "full");
        assert_eq!(r.next_release(), Some(10));
        assert_eq!(drain(&mut r, 5), Vec::<u8>::new());
        assert_eq!(drain(&mut r, 20), vec![2, 3, 4]);
        assert_eq!(drain(&mut r, 100), vec![1]);
        assert!(r.is_empty());
    }

    #[test]
    fn held_back_frame_follows_its_overtakers_or_times_out() {
        let mut r = HoldRing::new(8, 8);
        r.insert(&[1], 1, 1000, 2);
        assert!(r.has_waiting());
        r.insert(&[2], 1, 0, 0);
        r.insert(&[3], 1, 0, 0);
        r.insert(&[4], 1, 0, 0);
        assert!(!r.has_waiting());
        assert_eq!(drain(&mut r, 0), vec![2, 3, 1, 4]);
        r.insert(&[5], 1, 50, 1);
        assert_eq!(drain(&mut r, 49), Vec::<u8>::new());
        assert_eq!(drain(&mut r, 50), vec![5]);
        assert!(!r.has_waiting());
    }
}
