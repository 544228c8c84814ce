//! DQN's replay buffer for one never-ending stream.
//!
//! In a lifelong world the observation after transition `t` is the one before transition
//! `t + 1`, so each observation is stored once: a ring of `capacity + 1` observations serves
//! `capacity` transitions, `s_t` in slot `t % (capacity + 1)` and `s_{t+1}` in the next. Images
//! whose values are all 0 or 1 (JellyBean's) are stored as one byte per value: a million
//! transitions of 11x11x3 take 363 MB instead of the 2.9 GB of two f32 copies.

/// How observations are kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObsStorage {
    /// One byte per value, `round(255 v)`: exact for values `k / 255` (JellyBean's 0 and 1).
    U8,
    /// As given.
    F32,
}

#[derive(Debug, Clone, PartialEq)]
enum Store {
    U8(Vec<u8>),
    F32(Vec<f32>),
}

/// The ring buffer.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    capacity: usize,
    obs_len: usize,
    obs: Store,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    dones: Vec<u8>,
    /// Observations written so far (the stream's position).
    written: u64,
}

/// A sampled minibatch.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sample {
    /// `[batch, obs_len]` observations.
    pub obs: Vec<f32>,
    /// `[batch, obs_len]` next observations.
    pub next_obs: Vec<f32>,
    /// Actions.
    pub actions: Vec<u32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// 1 when the transition ended a soft horizon (no bootstrap).
    pub dones: Vec<f32>,
    /// The transitions' stream indices.
    pub indices: Vec<u64>,
}

impl Replay {
    /// An empty buffer for `capacity` transitions of `obs_len`-float observations.
    pub fn new(capacity: usize, obs_len: usize, storage: ObsStorage) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        let slots = (capacity + 1) * obs_len;
        Replay {
            capacity,
            obs_len,
            obs: match storage {
                ObsStorage::U8 => Store::U8(vec![0; slots]),
                ObsStorage::F32 => Store::F32(vec![0.0; slots]),
            },
            actions: vec![0; capacity],
            rewards: vec![0.0; capacity],
            dones: vec![0; capacity],
            written: 0,
        }
    }

    /// Transitions it can hold.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Heap bytes of the storage.
    pub fn bytes(&self) -> usize {
        let obs = match &self.obs {
            Store::U8(v) => v.len(),
            Store::F32(v) => v.len() * 4,
        };
        obs + self.capacity * (4 + 4 + 1)
    }

    /// Complete transitions stored (at most the capacity).
    pub fn len(&self) -> usize {
        (self.written.saturating_sub(1) as usize).min(self.capacity)
    }

    /// Whether no transition is complete yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether [`Replay::start`] was called.
    pub fn started(&self) -> bool {
        self.written > 0
    }

    /// Total transitions ever completed.
    pub fn transitions_seen(&self) -> u64 {
        self.written.saturating_sub(1)
    }

    fn put_obs(&mut self, slot: usize, obs: &[f32]) {
        let range = slot * self.obs_len..(slot + 1) * self.obs_len;
        match &mut self.obs {
            Store::U8(v) => {
                for (d, &s) in v[range].iter_mut().zip(obs) {
                    *d = (s * 255.0).round().clamp(0.0, 255.0) as u8;
                }
            }
            Store::F32(v) => v[range].copy_from_slice(obs),
        }
    }

    fn get_obs(&self, slot: usize, out: &mut Vec<f32>) {
        let range = slot * self.obs_len..(slot + 1) * self.obs_len;
        match &self.obs {
            Store::U8(v) => out.extend(v[range].iter().map(|&b| b as f32 / 255.0)),
            Store::F32(v) => out.extend_from_slice(&v[range]),
        }
    }

    /// Starts the stream (or continues it) with the observation before the next transition.
    /// Called once, before the first [`Replay::push`].
    pub fn start(&mut self, obs: &[f32]) {
        assert_eq!(obs.len(), self.obs_len, "observation size");
        assert_eq!(self.written, 0, "the stream has started");
        self.put_obs(0, obs);
        self.written = 1;
    }

    /// Appends the transition from the last observation: its action, reward, done flag and the
    /// observation it led to. The oldest transition is overwritten once the ring is full.
    pub fn push(&mut self, action: u32, reward: f32, done: bool, next_obs: &[f32]) {
        assert!(self.written > 0, "start the stream first");
        assert_eq!(next_obs.len(), self.obs_len, "observation size");
        let t = (self.written - 1) as usize; // the transition's stream index
        let i = t % self.capacity;
        self.actions[i] = action;
        self.rewards[i] = reward;
        self.dones[i] = done as u8;
        self.put_obs(self.written as usize % (self.capacity + 1), next_obs);
        self.written += 1;
    }

    /// The stream index of the `k`-th oldest transition held (`k < len`).
    pub fn index_of(&self, k: usize) -> u64 {
        self.transitions_seen() - self.len() as u64 + k as u64
    }

    /// The transitions with these stream indices (each must be held).
    pub fn gather(&self, indices: &[u64]) -> Sample {
        let mut s = Sample {
            obs: Vec::with_capacity(indices.len() * self.obs_len),
            next_obs: Vec::with_capacity(indices.len() * self.obs_len),
            ..Default::default()
        };
        let oldest = self.transitions_seen() - self.len() as u64;
        for &t in indices {
            assert!(
                t >= oldest && t < self.transitions_seen(),
                "transition {t} is not held"
            );
            let slots = self.capacity as u64 + 1;
            self.get_obs((t % slots) as usize, &mut s.obs);
            self.get_obs(((t + 1) % slots) as usize, &mut s.next_obs);
            let i = (t % self.capacity as u64) as usize;
            s.actions.push(self.actions[i]);
            s.rewards.push(self.rewards[i]);
            s.dones.push(self.dones[i] as f32);
            s.indices.push(t);
        }
        s
    }

    /// `batch` transitions drawn uniformly with replacement (SB3's `randint`).
    pub fn sample(
        &self,
        batch: usize,
        rng: &mut lifelong_numerics::rng::Xoshiro256PlusPlus,
    ) -> Sample {
        assert!(!self.is_empty(), "sampling an empty buffer");
        let idx: Vec<u64> = (0..batch)
            .map(|_| self.index_of(rng.below(self.len() as u64) as usize))
            .collect();
        self.gather(&idx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indexing_across_the_wrap() {
        // Capacity 3: observations o0..o5 and transitions t0..t4 (t_k: o_k -> o_{k+1}).
        let mut r = Replay::new(3, 2, ObsStorage::F32);
        let o = |k: usize| vec![k as f32, -(k as f32)];
        r.start(&o(0));
        assert!(r.is_empty());
        for k in 0..5 {
            r.push(k as u32, 10.0 + k as f32, k == 3, &o(k + 1));
        }
        assert_eq!(r.len(), 3);
        assert_eq!(r.transitions_seen(), 5);
        assert_eq!((r.index_of(0), r.index_of(2)), (2, 4));
        let s = r.gather(&[2, 3, 4]);
        assert_eq!(s.obs, [o(2), o(3), o(4)].concat());
        assert_eq!(s.next_obs, [o(3), o(4), o(5)].concat());
        assert_eq!(s.actions, vec![2, 3, 4]);
        assert_eq!(s.rewards, vec![12.0, 13.0, 14.0]);
        assert_eq!(s.dones, vec![0.0, 1.0, 0.0]);
    }

    #[test]
    #[should_panic(expected = "not held")]
    fn overwritten_transitions_are_gone() {
        let mut r = Replay::new(2, 1, ObsStorage::F32);
        r.start(&[0.0]);
        for k in 0..4 {
            r.push(0, 0.0, false, &[k as f32 + 1.0]);
        }
        r.gather(&[1]);
    }

    #[test]
    fn bytes_store_binary_images_exactly_and_a_million_fit() {
        let mut r = Replay::new(4, 3, ObsStorage::U8);
        r.start(&[0.0, 1.0, 1.0]);
        r.push(1, -1.0, false, &[1.0, 0.0, 1.0]);
        let s = r.gather(&[0]);
        assert_eq!(s.obs, vec![0.0, 1.0, 1.0]);
        assert_eq!(s.next_obs, vec![1.0, 0.0, 1.0]);
        let big = Replay::new(1_000_000, 363, ObsStorage::U8);
        assert!(big.bytes() < 400_000_000, "{} bytes", big.bytes());
    }
}

/// A sum tree over the ring's slots for prioritised replay (Schaul et al., 2016): each leaf
/// holds a slot's priority `p^alpha`, each inner node the sum of its children, so a draw
/// proportional to priority and an update both take O(log n).
#[derive(Debug, Clone, PartialEq)]
pub struct SumTree {
    leaves: usize,
    nodes: Vec<f64>,
}

impl SumTree {
    /// All-zero priorities for `capacity` slots.
    pub fn new(capacity: usize) -> Self {
        let leaves = capacity.next_power_of_two();
        SumTree {
            leaves,
            nodes: vec![0.0; 2 * leaves],
        }
    }

    /// Sum of all priorities.
    pub fn total(&self) -> f64 {
        self.nodes[1]
    }

    /// The priority of slot `i`.
    pub fn get(&self, i: usize) -> f64 {
        self.nodes[self.leaves + i]
    }

    /// Sets slot `i`'s priority.
    pub fn set(&mut self, i: usize, priority: f64) {
        let mut at = self.leaves + i;
        self.nodes[at] = priority;
        while at > 1 {
            at /= 2;
            self.nodes[at] = self.nodes[2 * at] + self.nodes[2 * at + 1];
        }
    }

    /// The slot where the running sum of priorities passes `mass` (`0 <= mass < total`).
    pub fn find(&self, mut mass: f64) -> usize {
        let mut at = 1;
        while at < self.leaves {
            let left = self.nodes[2 * at];
            if mass < left || self.nodes[2 * at + 1] == 0.0 {
                at *= 2;
            } else {
                mass -= left;
                at = 2 * at + 1;
            }
        }
        at - self.leaves
    }
}

/// Prioritised replay over a [`Replay`]: new transitions get the largest priority seen so far,
/// draws are stratified over the priority mass, and priorities follow `|TD error| + 1e-6`.
#[derive(Debug, Clone, PartialEq)]
pub struct Prioritized {
    /// Priority exponent (paper: 0.6).
    pub alpha: f64,
    /// Importance-sampling exponent (paper: 0, no correction).
    pub beta: f64,
    tree: SumTree,
    max_priority: f64,
}

impl Prioritized {
    /// Priorities for a buffer of `capacity` transitions.
    pub fn new(capacity: usize, alpha: f64, beta: f64) -> Self {
        Prioritized {
            alpha,
            beta,
            tree: SumTree::new(capacity),
            max_priority: 1.0,
        }
    }

    /// A transition was just stored in `slot`.
    pub fn added(&mut self, slot: usize) {
        self.tree.set(slot, self.max_priority.powf(self.alpha));
    }

    /// `batch` stream indices drawn in proportion to priority, and their importance weights
    /// `(N P(i))^-beta / max` (all 1 when beta is 0).
    pub fn sample(
        &self,
        replay: &Replay,
        batch: usize,
        rng: &mut lifelong_numerics::rng::Xoshiro256PlusPlus,
    ) -> (Vec<u64>, Vec<f32>) {
        let total = self.tree.total();
        let cap = replay.capacity() as u64;
        let oldest = replay.transitions_seen() - replay.len() as u64;
        let segment = total / batch as f64;
        let mut indices = Vec::with_capacity(batch);
        let mut probs = Vec::with_capacity(batch);
        for k in 0..batch {
            let mass = (k as f64 + rng.next_f64()) * segment;
            let slot = self.tree.find(mass.min(total * (1.0 - 1e-12))) as u64;
            // The stream index held in `slot`.
            let t = oldest + (slot + cap - oldest % cap) % cap;
            indices.push(t.min(replay.transitions_seen() - 1));
            probs.push(self.tree.get(slot as usize) / total);
        }
        let n = replay.len() as f64;
        let w: Vec<f64> = probs.iter().map(|&p| (n * p).powf(-self.beta)).collect();
        let max = w.iter().cloned().fold(f64::MIN_POSITIVE, f64::max);
        (indices, w.iter().map(|x| (x / max) as f32).collect())
    }

    /// New priorities from the TD errors of sampled stream indices.
    pub fn update(&mut self, replay: &Replay, indices: &[u64], td_errors: &[f32]) {
        let cap = replay.capacity() as u64;
        for (&t, &e) in indices.iter().zip(td_errors) {
            let p = e.abs() as f64 + 1e-6;
            self.max_priority = self.max_priority.max(p);
            self.tree.set((t % cap) as usize, p.powf(self.alpha));
        }
    }
}

#[cfg(test)]
mod per_tests {
    use super::*;
    use lifelong_numerics::rng::Xoshiro256PlusPlus;

    #[test]
    fn sum_tree_finds_by_mass() {
        let mut t = SumTree::new(5);
        for (i, p) in [1.0, 0.0, 3.0, 2.0, 4.0].into_iter().enumerate() {
            t.set(i, p);
        }
        assert_eq!(t.total(), 10.0);
        assert_eq!(t.find(0.5), 0);
        assert_eq!(t.find(1.0), 2);
        assert_eq!(t.find(3.99), 2);
        assert_eq!(t.find(4.0), 3);
        assert_eq!(t.find(9.99), 4);
    }

    #[test]
    fn draws_follow_priorities_across_the_wrap() {
        // Capacity 4, six transitions: t2..t5 are held, in slots 2, 3, 0, 1.
        let mut r = Replay::new(4, 1, ObsStorage::F32);
        let mut per = Prioritized::new(4, 1.0, 0.0);
        r.start(&[0.0]);
        for k in 0..6 {
            r.push(0, 0.0, false, &[k as f32 + 1.0]);
            per.added((k % 4) as usize);
        }
        // t4 (slot 0) gets priority 7, the others 1: 70% of draws.
        per.update(&r, &[2, 3, 4, 5], &[1.0, 1.0, 7.0, 1.0]);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let mut hits = [0usize; 6];
        for _ in 0..2000 {
            let (idx, w) = per.sample(&r, 10, &mut rng);
            assert!(w.iter().all(|&x| x == 1.0), "beta 0: no correction");
            for t in idx {
                hits[t as usize] += 1;
            }
        }
        assert_eq!(
            hits[0] + hits[1],
            0,
            "overwritten transitions are never drawn"
        );
        let share = hits[4] as f64 / 20_000.0;
        assert!((share - 0.7).abs() < 0.02, "{hits:?}");
    }
}
