//! JellyBean-Base: the Jelly Bean World configuration of the paper (docs/paper_setup.md
//! section 1).
//!
//! An infinite grid of 32 x 32 patches, each created the first time the agent's view touches it
//! and filled i.i.d. per cell (empty 0.787, banana 0.1065, onion 0.1065): the stationary law of
//! the paper's point process with constant intensity -2 and no interactions. A patch's content
//! depends only on the world seed and the patch's coordinates, so the world is the same whatever
//! order it is explored in. Items never regenerate; the agent collects what it walks onto.

use lifelong_numerics::rng::{Xoshiro256PlusPlus, mix64};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Side of a patch in cells.
pub const PATCH_SIZE: i64 = 32;
const PATCH_CELLS: usize = (PATCH_SIZE * PATCH_SIZE) as usize;

/// What a cell holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Item {
    /// Nothing.
    Empty = 0,
    /// A banana: green, +1 in the stationary world.
    Banana = 1,
    /// An onion: red, -1 in the stationary world.
    Onion = 2,
}

/// Colour of an empty cell.
pub const EMPTY_RGB: [f32; 3] = [0.0, 0.0, 0.0];
/// Colour of a banana.
pub const BANANA_RGB: [f32; 3] = [0.0, 1.0, 0.0];
/// Colour of an onion.
pub const ONION_RGB: [f32; 3] = [1.0, 0.0, 0.0];
/// Colour of the agent, drawn at the centre of its view.
pub const AGENT_RGB: [f32; 3] = [0.0, 0.0, 1.0];

impl Item {
    /// The item's colour in the vision image.
    pub fn rgb(self) -> [f32; 3] {
        match self {
            Item::Empty => EMPTY_RGB,
            Item::Banana => BANANA_RGB,
            Item::Onion => ONION_RGB,
        }
    }
}

/// The three actions of JellyBean-Base (`Discrete(3)`; there is no no-op).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Move one cell in the heading's direction.
    Forward = 0,
    /// Turn 90 degrees counter-clockwise, staying on the cell.
    TurnLeft = 1,
    /// Turn 90 degrees clockwise, staying on the cell.
    TurnRight = 2,
}

impl Action {
    /// All actions, by index.
    pub const ALL: [Action; 3] = [Action::Forward, Action::TurnLeft, Action::TurnRight];

    /// The action with index `index`, if there is one.
    pub fn from_index(index: usize) -> Option<Action> {
        Self::ALL.get(index).copied()
    }
}

/// Where the agent faces. The agent starts facing up (+y).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Heading {
    /// +y
    Up = 0,
    /// +x
    Right = 1,
    /// -y
    Down = 2,
    /// -x
    Left = 3,
}

impl Heading {
    const CLOCKWISE: [Heading; 4] = [Heading::Up, Heading::Right, Heading::Down, Heading::Left];

    /// The unit step forward, (dx, dy).
    pub fn forward(self) -> (i64, i64) {
        match self {
            Heading::Up => (0, 1),
            Heading::Right => (1, 0),
            Heading::Down => (0, -1),
            Heading::Left => (-1, 0),
        }
    }

    /// The unit step to the agent's right, (dx, dy).
    pub fn right(self) -> (i64, i64) {
        let (fx, fy) = self.forward();
        (fy, -fx)
    }

    fn turned_right(self) -> Heading {
        Self::CLOCKWISE[(self as usize + 1) % 4]
    }

    fn turned_left(self) -> Heading {
        Self::CLOCKWISE[(self as usize + 3) % 4]
    }
}

/// Parameters of the world. `Default` is JellyBean-Base.
#[derive(Debug, Clone, PartialEq)]
pub struct JellyBeanConfig {
    /// Cells seen in each direction; the view is (2r+1) x (2r+1). Paper: 5 (an 11 x 11 image).
    /// At most 15, so that a view spans at most 2 x 2 patches.
    pub vision_range: u32,
    /// Probability that a new cell holds a banana. Paper: 0.1065.
    pub banana_probability: f64,
    /// Probability that a new cell holds an onion. Paper: 0.1065.
    pub onion_probability: f64,
}

impl Default for JellyBeanConfig {
    fn default() -> Self {
        JellyBeanConfig {
            vision_range: 5,
            banana_probability: 0.1065,
            onion_probability: 0.1065,
        }
    }
}

/// A JellyBean parameter outside its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum JellyBeanConfigError {
    /// vision_range outside 1..=15.
    #[error("vision_range is {0}: expected 1 to 15 cells (the view must fit in 2 x 2 patches)")]
    VisionRange(u32),
    /// A probability outside [0, 1] or not finite.
    #[error("{field} is {value}: expected a probability in [0, 1]")]
    Probability {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The two item probabilities add up to more than 1.
    #[error("banana_probability + onion_probability is {0}: expected at most 1")]
    ProbabilitySum(f64),
}

impl JellyBeanConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), JellyBeanConfigError> {
        if !(1..=15).contains(&self.vision_range) {
            return Err(JellyBeanConfigError::VisionRange(self.vision_range));
        }
        for (field, value) in [
            ("banana_probability", self.banana_probability),
            ("onion_probability", self.onion_probability),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(JellyBeanConfigError::Probability { field, value });
            }
        }
        let sum = self.banana_probability + self.onion_probability;
        if sum > 1.0 {
            return Err(JellyBeanConfigError::ProbabilitySum(sum));
        }
        Ok(())
    }

    /// Side of the square view in cells, 2r+1.
    pub fn view_side(&self) -> usize {
        2 * self.vision_range as usize + 1
    }

    /// Length of the observation vector, side x side x 3.
    pub fn obs_len(&self) -> usize {
        self.view_side() * self.view_side() * 3
    }
}

/// Items collected by one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Collected {
    /// Bananas picked up (0 or 1).
    pub bananas: u32,
    /// Onions picked up (0 or 1).
    pub onions: u32,
}

/// Items collected since the world began.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Inventory {
    /// Bananas.
    pub bananas: u64,
    /// Onions.
    pub onions: u64,
}

/// FxHash's multiply-rotate: patch keys are small integers, and SipHash costs more than the
/// rest of a step.
#[derive(Default)]
struct PatchKeyHasher(u64);

impl Hasher for PatchKeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x517C_C1B7_2722_0A95);
    }
}

type PatchMap = HashMap<(i64, i64), u32, BuildHasherDefault<PatchKeyHasher>>;

/// The patches the view covers: patch columns px0..=px1 and rows py0..=py1, and their slots.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ViewPatches {
    key: (i64, i64, i64, i64),
    slots: [u32; 4],
}

/// The JellyBean world: the grid, the agent and its inventory.
#[derive(Debug, Clone)]
pub struct JellyBean {
    config: JellyBeanConfig,
    seed: u64,
    banana_below: u64,
    item_below: u64,
    patch_slots: PatchMap,
    patches: Vec<[Item; PATCH_CELLS]>,
    x: i64,
    y: i64,
    heading: Heading,
    inventory: Inventory,
    view_patches: Option<ViewPatches>,
    /// For each heading, the world-aligned window index seen at each egocentric view cell.
    egocentric: [Vec<u16>; 4],
    window: Vec<Item>,
}

impl JellyBean {
    /// A new world for `seed`, the agent at (0, 0) facing up. The start cell is empty.
    pub fn new(config: JellyBeanConfig, seed: u64) -> Result<Self, JellyBeanConfigError> {
        config.validate()?;
        let to_threshold = |p: f64| (p * (1u64 << 32) as f64).round() as u64;
        let banana_below = to_threshold(config.banana_probability);
        let item_below = to_threshold(config.banana_probability + config.onion_probability);
        let side = config.view_side();
        let r = config.vision_range as i64;
        let egocentric = Heading::CLOCKWISE.map(|h| {
            let (fx, fy) = h.forward();
            let (rx, ry) = h.right();
            let mut table = Vec::with_capacity(side * side);
            // View axis 0 runs from the agent's left to its right, axis 1 from behind to in front.
            for i in -r..=r {
                for j in -r..=r {
                    let dx = i * rx + j * fx;
                    let dy = i * ry + j * fy;
                    table.push(((dy + r) as usize * side + (dx + r) as usize) as u16);
                }
            }
            table
        });
        let mut world = JellyBean {
            config,
            seed,
            banana_below,
            item_below,
            patch_slots: PatchMap::default(),
            patches: Vec::new(),
            x: 0,
            y: 0,
            heading: Heading::Up,
            inventory: Inventory::default(),
            view_patches: None,
            egocentric,
            window: vec![Item::Empty; side * side],
        };
        *world.cell_mut(0, 0) = Item::Empty;
        Ok(world)
    }

    /// The world's parameters.
    pub fn config(&self) -> &JellyBeanConfig {
        &self.config
    }

    /// The agent's cell.
    pub fn position(&self) -> (i64, i64) {
        (self.x, self.y)
    }

    /// Where the agent faces.
    pub fn heading(&self) -> Heading {
        self.heading
    }

    /// Everything collected so far.
    pub fn inventory(&self) -> Inventory {
        self.inventory
    }

    /// Patches created so far (the explored area, in patches).
    pub fn patch_count(&self) -> usize {
        self.patches.len()
    }

    /// Heap bytes held for the grid: patch storage plus the patch index, as allocated.
    pub fn grid_bytes(&self) -> usize {
        let index_entry = std::mem::size_of::<((i64, i64), u32)>() + 1; // + hashbrown's control byte
        self.patches.capacity() * std::mem::size_of::<[Item; PATCH_CELLS]>()
            + self.patch_slots.capacity() * index_entry
    }

    /// What the cell at (x, y) holds, creating its patch if needed.
    pub fn item_at(&mut self, x: i64, y: i64) -> Item {
        *self.cell_mut(x, y)
    }

    /// Applies one action and returns what it collected.
    pub fn step(&mut self, action: Action) -> Collected {
        match action {
            Action::TurnLeft => self.heading = self.heading.turned_left(),
            Action::TurnRight => self.heading = self.heading.turned_right(),
            Action::Forward => {
                let (dx, dy) = self.heading.forward();
                self.x += dx;
                self.y += dy;
                let cell = self.cell_mut(self.x, self.y);
                let taken = std::mem::replace(cell, Item::Empty);
                match taken {
                    Item::Empty => {}
                    Item::Banana => {
                        self.inventory.bananas += 1;
                        return Collected {
                            bananas: 1,
                            onions: 0,
                        };
                    }
                    Item::Onion => {
                        self.inventory.onions += 1;
                        return Collected {
                            bananas: 0,
                            onions: 1,
                        };
                    }
                }
            }
        }
        Collected::default()
    }

    /// The egocentric view as items, row-major over (axis 0: left to right, axis 1: behind to
    /// front). The agent's own cell is at the centre and is always empty.
    pub fn view_items(&mut self, out: &mut [Item]) {
        assert_eq!(
            out.len(),
            self.window.len(),
            "view buffer has the wrong size"
        );
        self.fill_window();
        let table = &self.egocentric[self.heading as usize];
        for (o, &w) in out.iter_mut().zip(table) {
            *o = self.window[w as usize];
        }
    }

    /// The egocentric vision image: side x side x 3 floats in {0, 1}, channel last, indexed
    /// `(i * side + j) * 3 + c` with i from the agent's left to its right and j from behind to
    /// in front. Items are green (banana) and red (onion); the agent is blue at the centre.
    pub fn observe(&mut self, out: &mut [f32]) {
        assert_eq!(
            out.len(),
            self.config.obs_len(),
            "observation buffer has the wrong size"
        );
        self.fill_window();
        let table = &self.egocentric[self.heading as usize];
        for (pixel, &w) in out.chunks_exact_mut(3).zip(table) {
            pixel.copy_from_slice(&self.window[w as usize].rgb());
        }
        let centre = self.window.len() / 2;
        out[centre * 3..centre * 3 + 3].copy_from_slice(&AGENT_RGB);
    }

    /// Copies the world-aligned (2r+1)^2 window around the agent into `self.window`, row by
    /// row, from at most 2 x 2 patches.
    fn fill_window(&mut self) {
        let r = self.config.vision_range as i64;
        let side = self.config.view_side();
        let (x0, y0) = (self.x - r, self.y - r);
        let (x1, y1) = (self.x + r, self.y + r);
        let key = (
            x0.div_euclid(PATCH_SIZE),
            x1.div_euclid(PATCH_SIZE),
            y0.div_euclid(PATCH_SIZE),
            y1.div_euclid(PATCH_SIZE),
        );
        let vp = match self.view_patches {
            Some(vp) if vp.key == key => vp,
            _ => {
                let (px0, px1, py0, py1) = key;
                let slots = [
                    self.patch_slot(px0, py0),
                    self.patch_slot(px1, py0),
                    self.patch_slot(px0, py1),
                    self.patch_slot(px1, py1),
                ];
                let vp = ViewPatches { key, slots };
                self.view_patches = Some(vp);
                vp
            }
        };
        let (px0, _, py0, _) = key;
        // Columns x0..split come from patch column px0, split..=x1 from px1.
        let split = ((px0 + 1) * PATCH_SIZE).min(x1 + 1);
        let left_len = (split - x0) as usize;
        let lx0 = (x0 - px0 * PATCH_SIZE) as usize;
        for (row, wy) in (y0..=y1).enumerate() {
            let upper = (wy.div_euclid(PATCH_SIZE) != py0) as usize;
            let ly = wy.rem_euclid(PATCH_SIZE) as usize * PATCH_SIZE as usize;
            let dst = &mut self.window[row * side..(row + 1) * side];
            let left = &self.patches[vp.slots[2 * upper] as usize];
            dst[..left_len].copy_from_slice(&left[ly + lx0..ly + lx0 + left_len]);
            if left_len < side {
                let right = &self.patches[vp.slots[2 * upper + 1] as usize];
                dst[left_len..].copy_from_slice(&right[ly..ly + side - left_len]);
            }
        }
    }

    fn cell_mut(&mut self, x: i64, y: i64) -> &mut Item {
        let slot = self.patch_slot(x.div_euclid(PATCH_SIZE), y.div_euclid(PATCH_SIZE));
        let local = (y.rem_euclid(PATCH_SIZE) * PATCH_SIZE + x.rem_euclid(PATCH_SIZE)) as usize;
        &mut self.patches[slot as usize][local]
    }

    /// The storage slot of patch (px, py), creating the patch on first use.
    fn patch_slot(&mut self, px: i64, py: i64) -> u32 {
        if let Some(&slot) = self.patch_slots.get(&(px, py)) {
            return slot;
        }
        let slot = u32::try_from(self.patches.len()).expect("fewer than 2^32 patches");
        let patch = self.generate_patch(px, py);
        self.patches.push(patch);
        self.patch_slots.insert((px, py), slot);
        slot
    }

    /// A patch's content, a pure function of (seed, px, py).
    fn generate_patch(&self, px: i64, py: i64) -> [Item; PATCH_CELLS] {
        let key = mix64(self.seed ^ mix64(px as u64 ^ mix64(py as u64).rotate_left(32)));
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(key);
        let mut cells = [Item::Empty; PATCH_CELLS];
        for pair in cells.chunks_exact_mut(2) {
            let bits = rng.next_u64();
            for (cell, u) in pair.iter_mut().zip([bits & 0xFFFF_FFFF, bits >> 32]) {
                *cell = if u < self.banana_below {
                    Item::Banana
                } else if u < self.item_below {
                    Item::Onion
                } else {
                    Item::Empty
                };
            }
        }
        cells
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world(seed: u64) -> JellyBean {
        JellyBean::new(JellyBeanConfig::default(), seed).unwrap()
    }

    #[test]
    fn turning_cycles_through_headings_and_does_not_move() {
        let mut w = world(1);
        let seen: Vec<_> = (0..4)
            .map(|_| {
                w.step(Action::TurnRight);
                w.heading()
            })
            .collect();
        assert_eq!(
            seen,
            [Heading::Right, Heading::Down, Heading::Left, Heading::Up]
        );
        w.step(Action::TurnLeft);
        assert_eq!(w.heading(), Heading::Left);
        assert_eq!(w.position(), (0, 0));
        w.step(Action::Forward);
        assert_eq!(w.position(), (-1, 0));
    }

    #[test]
    fn view_is_egocentric() {
        let mut w = world(3);
        let side = 11;
        let mut view = vec![Item::Empty; side * side];
        // Facing up: axis 0 = +x (right), axis 1 = +y (front).
        w.view_items(&mut view);
        for (i, j) in [(0, 0), (10, 3), (4, 10), (7, 7)] {
            let expected = w.item_at(i as i64 - 5, j as i64 - 5);
            assert_eq!(view[i * side + j], expected, "up, cell ({i}, {j})");
        }
        // Facing right: front = +x, right = -y.
        w.step(Action::TurnRight);
        w.view_items(&mut view);
        for (i, j) in [(0, 0), (10, 3), (4, 10), (7, 7)] {
            let (di, dj) = (i as i64 - 5, j as i64 - 5);
            let expected = w.item_at(dj, -di);
            assert_eq!(view[i * side + j], expected, "right, cell ({i}, {j})");
        }
    }

    #[test]
    fn observation_colours_items_and_agent() {
        let mut w = world(5);
        let mut view = vec![Item::Empty; 121];
        let mut obs = vec![0.0; 363];
        w.view_items(&mut view);
        w.observe(&mut obs);
        for (k, item) in view.iter().enumerate() {
            let expected = if k == 60 { AGENT_RGB } else { item.rgb() };
            assert_eq!(&obs[k * 3..k * 3 + 3], &expected, "cell {k}");
        }
    }

    #[test]
    fn view_across_patch_borders_matches_cell_lookups() {
        // Walk across the corner of four patches and compare the window with item_at.
        let mut w = world(11);
        let mut view = vec![Item::Empty; 121];
        for _ in 0..40 {
            w.step(Action::Forward);
            w.view_items(&mut view);
            let (x, y) = w.position();
            for i in 0..11 {
                for j in 0..11 {
                    let expected = w.item_at(x + i as i64 - 5, y + j as i64 - 5);
                    assert_eq!(view[i * 11 + j], expected);
                }
            }
        }
        w.step(Action::TurnLeft);
        for _ in 0..70 {
            w.step(Action::Forward);
            w.view_items(&mut view);
            let (x, y) = w.position();
            // Facing left: front = -x, right = +y.
            for i in 0..11 {
                for j in 0..11 {
                    let (di, dj) = (i as i64 - 5, j as i64 - 5);
                    assert_eq!(view[i * 11 + j], w.item_at(x - dj, y + di));
                }
            }
        }
    }

    #[test]
    fn same_seed_same_world_different_seed_different_world() {
        let cells = |seed: u64, order: &[(i64, i64)]| {
            let mut w = world(seed);
            let mut seen = HashMap::new();
            for &(px, py) in order {
                for k in 0..32 {
                    let (x, y) = (px * 32 + k, py * 32 + (k * 7) % 32);
                    seen.insert((x, y), w.item_at(x, y));
                }
            }
            let mut v: Vec<_> = seen.into_iter().collect();
            v.sort_by_key(|(k, _)| *k);
            v
        };
        let order = [(0, 0), (-3, 2), (5, -7), (1, 1)];
        let reversed: Vec<_> = order.iter().rev().copied().collect();
        assert_eq!(
            cells(42, &order),
            cells(42, &reversed),
            "exploration order changed the world"
        );
        assert_ne!(cells(42, &order), cells(43, &order));
    }

    #[test]
    fn item_frequencies_match_the_per_cell_law() {
        let mut w = world(2024);
        let (mut bananas, mut onions, mut total) = (0u64, 0u64, 0u64);
        for px in -10..10 {
            for py in -10..10 {
                for k in 0..1024 {
                    match w.item_at(px * 32 + k % 32, py * 32 + k / 32) {
                        Item::Banana => bananas += 1,
                        Item::Onion => onions += 1,
                        Item::Empty => {}
                    }
                    total += 1;
                }
            }
        }
        // 409,600 cells: the sd of each fraction is sqrt(0.1065 * 0.8935 / 409600) = 4.8e-4.
        // (The start cell was cleared: a 2.4e-6 bias.) Allow 5 sd.
        for (name, count) in [("banana", bananas), ("onion", onions)] {
            let p = count as f64 / total as f64;
            assert!((p - 0.1065).abs() < 5.0 * 4.8e-4, "{name} frequency {p}");
        }
    }

    #[test]
    fn collected_items_never_reappear() {
        let mut w = world(9);
        let mut collected = 0;
        let mut path = Vec::new();
        for _ in 0..300 {
            let c = w.step(Action::Forward);
            collected += c.bananas + c.onions;
            path.push(w.position());
        }
        assert!(
            collected > 20,
            "a 300-cell line should hold about 64 items, got {collected}"
        );
        assert_eq!(
            w.inventory().bananas + w.inventory().onions,
            collected as u64,
            "inventory counts every item"
        );
        for &(x, y) in &path {
            assert_eq!(w.item_at(x, y), Item::Empty);
        }
        // Walk back along the same line: nothing to collect.
        w.step(Action::TurnLeft);
        w.step(Action::TurnLeft);
        for _ in 0..299 {
            assert_eq!(w.step(Action::Forward), Collected::default());
        }
    }

    #[test]
    fn memory_grows_with_explored_patches_only() {
        let mut w = world(1);
        let mut obs = vec![0.0; 363];
        for _ in 0..10_000 {
            w.step(Action::TurnLeft);
            w.observe(&mut obs);
        }
        // The view around (0, 0) touches the four patches that meet there.
        assert_eq!(
            w.patch_count(),
            4,
            "turning on the spot explores nothing new"
        );
        for _ in 0..320 {
            w.step(Action::Forward);
            w.observe(&mut obs);
        }
        // The view spans x in [-5, 5] (2 patch columns) and y in [-5, 325] (12 patch rows).
        assert_eq!(w.patch_count(), 24);
    }

    #[test]
    fn bad_config_is_rejected() {
        let bad = JellyBeanConfig {
            vision_range: 16,
            ..Default::default()
        };
        assert_eq!(
            JellyBean::new(bad, 0).unwrap_err(),
            JellyBeanConfigError::VisionRange(16)
        );
        let bad = JellyBeanConfig {
            banana_probability: 0.7,
            onion_probability: 0.4,
            ..Default::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(JellyBeanConfigError::ProbabilitySum(_))
        ));
    }
}
