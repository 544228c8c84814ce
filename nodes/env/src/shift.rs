//! What shifts do to a world (docs/paper_setup.md section 2). When they happen is the shift
//! scheduler's business: here a shift is applied with an intensity in [0, 1] that the schedule
//! computed for the step.
//!
//! A [`ShiftState`] is the composition of every shift at one step, in the order they are listed:
//! image transforms run in that order, reward inversions multiply, and CartPole parameter shifts
//! each move the parameters part of the way from where the previous one left them.

use crate::WorldKind;
use crate::cartpole::CartPoleParams;
use crate::jellybean::{BANANA_RGB, EMPTY_RGB, ONION_RGB};

/// A kind of non-stationarity and its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShiftKind {
    /// Item rewards are multiplied by `1 - 2 * intensity` (+1 becomes -1 at full intensity).
    RewardInversion,
    /// The egocentric image is rotated counter-clockwise by `quarter_turns` x 90 degrees, as
    /// `numpy.rot90(image, quarter_turns)` rotates it.
    Rotation {
        /// 0 to 3.
        quarter_turns: u8,
    },
    /// Colours are remapped by quadrant of the image, as in the reference code.
    ColourSwap,
    /// Empty (black) and green cells swap colours everywhere.
    GreenWhiteSwap,
    /// CartPole's parameters move towards these values.
    CartPoleParams(CartPoleTargets),
}

/// The values a CartPole parameter shift moves towards; `None` leaves a parameter alone.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CartPoleTargets {
    /// Cart mass, kg.
    pub cart_mass: Option<f64>,
    /// Pole half-length, m.
    pub pole_half_length: Option<f64>,
    /// Force, N (negative inverts the actions).
    pub force_mag: Option<f64>,
}

/// A shift that cannot exist.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ShiftError {
    /// A rotation that is not a multiple of 90 degrees.
    #[error("rotation of {0} degrees: expected a multiple of 90 (..., -90, 0, 90, 180, 270, ...)")]
    RotationNotQuarterTurn(i64),
    /// A CartPole target that is not finite, or outside its parameter's plausible range.
    #[error("target: {0}")]
    BadTarget(crate::cartpole::CartPoleParamError),
    /// A CartPole parameter shift that changes nothing.
    #[error(
        "cartpole_params names no parameter: expected at least one of cart_mass, pole_half_length, force_mag"
    )]
    NoTarget,
    /// A shift applied to a world it does not belong to.
    #[error("{kind} shifts apply to the {expected} world, not to {world}")]
    WrongWorld {
        /// The shift's kind name.
        kind: &'static str,
        /// The world it was given to.
        world: WorldKind,
        /// The world it belongs to.
        expected: WorldKind,
    },
}

impl ShiftKind {
    /// Every kind's name, as in configs and `ShiftSpec.kind`.
    pub const NAMES: [&'static str; 5] = [
        "reward_inversion",
        "rotation",
        "colour_swap",
        "gw_swap",
        "cartpole_params",
    ];

    /// A rotation by `degrees` (any multiple of 90, negative included).
    pub fn rotation(degrees: i64) -> Result<Self, ShiftError> {
        if degrees % 90 != 0 {
            return Err(ShiftError::RotationNotQuarterTurn(degrees));
        }
        Ok(ShiftKind::Rotation {
            quarter_turns: (degrees / 90).rem_euclid(4) as u8,
        })
    }

    /// A CartPole parameter shift, checked.
    pub fn cartpole_params(targets: CartPoleTargets) -> Result<Self, ShiftError> {
        let CartPoleTargets {
            cart_mass,
            pole_half_length,
            force_mag,
        } = targets;
        if cart_mass.is_none() && pole_half_length.is_none() && force_mag.is_none() {
            return Err(ShiftError::NoTarget);
        }
        for (field, value) in [
            ("cart_mass", cart_mass),
            ("pole_half_length", pole_half_length),
            ("force_mag", force_mag),
        ] {
            if let Some(value) = value {
                crate::cartpole::check_param(field, value).map_err(ShiftError::BadTarget)?;
            }
        }
        Ok(ShiftKind::CartPoleParams(targets))
    }

    /// The kind's name, as in configs and `ShiftSpec.kind`.
    pub fn name(&self) -> &'static str {
        match self {
            ShiftKind::RewardInversion => "reward_inversion",
            ShiftKind::Rotation { .. } => "rotation",
            ShiftKind::ColourSwap => "colour_swap",
            ShiftKind::GreenWhiteSwap => "gw_swap",
            ShiftKind::CartPoleParams(_) => "cartpole_params",
        }
    }

    /// The world this shift acts on.
    pub fn world(&self) -> WorldKind {
        match self {
            ShiftKind::CartPoleParams(_) => WorldKind::CartPole,
            _ => WorldKind::JellyBean,
        }
    }

    /// Whether intensities between 0 and 1 mean something (gradual schedules need this).
    pub fn is_continuous(&self) -> bool {
        matches!(
            self,
            ShiftKind::RewardInversion | ShiftKind::CartPoleParams(_)
        )
    }

    /// Checks that the shift belongs to `world`.
    pub fn check_world(&self, world: WorldKind) -> Result<(), ShiftError> {
        if self.world() == world {
            Ok(())
        } else {
            Err(ShiftError::WrongWorld {
                kind: self.name(),
                world,
                expected: self.world(),
            })
        }
    }
}

/// An image transform, applied to a side x side x 3 image.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ImageOp {
    Rotate(u8),
    ColourSwap,
    GreenWhiteSwap,
}

/// Every shift in force at one step, composed in order.
#[derive(Debug, Clone, PartialEq)]
pub struct ShiftState {
    reward_weight: f64,
    image_ops: Vec<ImageOp>,
    cartpole: Vec<(CartPoleTargets, f64)>,
}

impl Default for ShiftState {
    fn default() -> Self {
        Self::identity()
    }
}

impl ShiftState {
    /// No shift at all.
    pub fn identity() -> Self {
        ShiftState {
            reward_weight: 1.0,
            image_ops: Vec::new(),
            cartpole: Vec::new(),
        }
    }

    /// Back to no shift at all, keeping allocations.
    pub fn clear(&mut self) {
        self.reward_weight = 1.0;
        self.image_ops.clear();
        self.cartpole.clear();
    }

    /// Composes `kind` at `intensity` (clamped to [0, 1]) after the shifts already pushed.
    /// Discrete shifts (the image transforms) are on for any intensity above 0.
    pub fn push(&mut self, kind: &ShiftKind, intensity: f64) {
        let intensity = intensity.clamp(0.0, 1.0);
        if intensity == 0.0 {
            return;
        }
        match *kind {
            ShiftKind::RewardInversion => self.reward_weight *= 1.0 - 2.0 * intensity,
            ShiftKind::Rotation { quarter_turns } => {
                if quarter_turns % 4 != 0 {
                    self.image_ops.push(ImageOp::Rotate(quarter_turns % 4));
                }
            }
            ShiftKind::ColourSwap => self.image_ops.push(ImageOp::ColourSwap),
            ShiftKind::GreenWhiteSwap => self.image_ops.push(ImageOp::GreenWhiteSwap),
            ShiftKind::CartPoleParams(targets) => self.cartpole.push((targets, intensity)),
        }
    }

    /// Whether this state changes nothing.
    pub fn is_identity(&self) -> bool {
        self.reward_weight == 1.0 && self.image_ops.is_empty() && self.cartpole.is_empty()
    }

    /// The factor on item rewards (1 unshifted, -1 fully inverted).
    pub fn reward_weight(&self) -> f64 {
        self.reward_weight
    }

    /// Whether any image transform is in force.
    pub fn transforms_images(&self) -> bool {
        !self.image_ops.is_empty()
    }

    /// The CartPole parameters in force, starting from the world's own.
    pub fn cartpole_params(&self, base: &CartPoleParams) -> CartPoleParams {
        let mut p = *base;
        let towards = |value: &mut f64, target: Option<f64>, intensity: f64| {
            if let Some(target) = target {
                *value += intensity * (target - *value);
            }
        };
        for (t, intensity) in &self.cartpole {
            towards(&mut p.cart_mass, t.cart_mass, *intensity);
            towards(&mut p.pole_half_length, t.pole_half_length, *intensity);
            towards(&mut p.force_mag, t.force_mag, *intensity);
        }
        p
    }

    /// Applies the image transforms, in order, to a side x side x 3 image (layout as
    /// [`crate::jellybean::JellyBean::observe`]). `scratch` must be as long as `image`.
    pub fn transform_image(&self, image: &mut [f32], side: usize, scratch: &mut [f32]) {
        assert_eq!(image.len(), side * side * 3, "image is not side x side x 3");
        for op in &self.image_ops {
            match *op {
                ImageOp::Rotate(k) => rotate_quarter_turns(image, side, k, scratch),
                ImageOp::ColourSwap => colour_swap(image, side),
                ImageOp::GreenWhiteSwap => green_white_swap(image),
            }
        }
    }
}

/// `numpy.rot90(image, k)` on the first two axes: one quarter turn maps
/// `out[i][j] = in[j][side - 1 - i]`.
pub fn rotate_quarter_turns(image: &mut [f32], side: usize, k: u8, scratch: &mut [f32]) {
    let k = k % 4;
    if k == 0 {
        return;
    }
    scratch[..image.len()].copy_from_slice(image);
    let n = side - 1;
    for i in 0..side {
        for j in 0..side {
            let (si, sj) = match k {
                1 => (j, n - i),
                2 => (n - i, n - j),
                _ => (n - j, i),
            };
            let dst = (i * side + j) * 3;
            let src = (si * side + sj) * 3;
            image[dst..dst + 3].copy_from_slice(&scratch[src..src + 3]);
        }
    }
}

const GREEN: [f32; 3] = [0.0, 1.0, 0.0];
const RED: [f32; 3] = [1.0, 0.0, 0.0];
const WHITE: [f32; 3] = [1.0, 1.0, 1.0];
const CYAN: [f32; 3] = [0.0, 1.0, 1.0];
const YELLOW: [f32; 3] = [1.0, 1.0, 0.0];
const MAGENTA: [f32; 3] = [1.0, 0.0, 1.0];
const BLACK: [f32; 3] = [0.0, 0.0, 0.0];

/// What empty, green and red become in each quadrant: `[axis0 low/high][axis1 low/high]`,
/// each `[empty, green, red]` (docs/paper_setup.md section 2.5, read from the reference code).
const COLOUR_SWAP_TABLE: [[[[f32; 3]; 3]; 2]; 2] = [
    [[GREEN, RED, BLACK], [CYAN, YELLOW, MAGENTA]], // [:5, :5], [:5, 5:]
    [[RED, WHITE, GREEN], [WHITE, RED, CYAN]],      // [5:, :5], [5:, 5:]
];

/// The quadrant colour swap. Quadrants split at index `side / 2` (5 for an 11 x 11 image) on
/// both axes, the centre row and column going to the upper halves as `[5:]` does in numpy.
/// Masks come from the image as it is before the swap; other colours (the agent) stay.
pub fn colour_swap(image: &mut [f32], side: usize) {
    let half = side / 2;
    for i in 0..side {
        for j in 0..side {
            let k = (i * side + j) * 3;
            let pixel = &mut image[k..k + 3];
            let which = if pixel == EMPTY_RGB {
                0
            } else if pixel == BANANA_RGB {
                1
            } else if pixel == ONION_RGB {
                2
            } else {
                continue;
            };
            pixel.copy_from_slice(
                &COLOUR_SWAP_TABLE[(i >= half) as usize][(j >= half) as usize][which],
            );
        }
    }
}

/// Empty and green swap; red and the agent stay.
pub fn green_white_swap(image: &mut [f32]) {
    for pixel in image.chunks_exact_mut(3) {
        if pixel == EMPTY_RGB {
            pixel.copy_from_slice(&BANANA_RGB);
        } else if pixel == BANANA_RGB {
            pixel.copy_from_slice(&EMPTY_RGB);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An image whose every pixel is distinct, so a permutation can be read off it.
    fn numbered(side: usize) -> Vec<f32> {
        (0..side * side * 3).map(|v| v as f32).collect()
    }

    #[test]
    fn quarter_turn_is_numpy_rot90() {
        // numpy.rot90([[1, 2], [3, 4]]) == [[2, 4], [1, 3]] (one value per pixel here).
        let mut img: Vec<f32> = [1.0, 2.0, 3.0, 4.0]
            .iter()
            .flat_map(|&v| [v, v, v])
            .collect();
        let mut scratch = vec![0.0; 12];
        rotate_quarter_turns(&mut img, 2, 1, &mut scratch);
        let firsts: Vec<f32> = img.chunks(3).map(|p| p[0]).collect();
        assert_eq!(firsts, [2.0, 4.0, 1.0, 3.0]);
    }

    #[test]
    fn rotations_compose_to_identity() {
        let side = 11;
        let original = numbered(side);
        let mut scratch = vec![0.0; original.len()];
        for (a, b) in [(1, 3), (2, 2), (3, 1)] {
            let mut img = original.clone();
            rotate_quarter_turns(&mut img, side, a, &mut scratch);
            assert_ne!(img, original);
            rotate_quarter_turns(&mut img, side, b, &mut scratch);
            assert_eq!(img, original, "{a} + {b} quarter turns");
        }
        let mut img = original.clone();
        for _ in 0..4 {
            rotate_quarter_turns(&mut img, side, 1, &mut scratch);
        }
        assert_eq!(img, original);
        // 180 degrees maps (i, j) to (10 - i, 10 - j).
        let mut img = original.clone();
        rotate_quarter_turns(&mut img, side, 2, &mut scratch);
        assert_eq!(&img[0..3], &original[(120 * 3)..(120 * 3 + 3)]);
    }

    #[test]
    fn rotation_degrees_map_to_quarter_turns() {
        assert_eq!(
            ShiftKind::rotation(180),
            Ok(ShiftKind::Rotation { quarter_turns: 2 })
        );
        assert_eq!(
            ShiftKind::rotation(-90),
            Ok(ShiftKind::Rotation { quarter_turns: 3 })
        );
        assert_eq!(
            ShiftKind::rotation(450),
            Ok(ShiftKind::Rotation { quarter_turns: 1 })
        );
        assert_eq!(
            ShiftKind::rotation(45),
            Err(ShiftError::RotationNotQuarterTurn(45))
        );
    }

    #[test]
    fn colour_swap_table_cell_by_cell() {
        let side = 11;
        // (a cell of the quadrant, what [empty, green, red] become), straight from the table of
        // docs/paper_setup.md section 2.5.
        let all = [
            ((0, 0), [GREEN, RED, BLACK]),
            ((4, 4), [GREEN, RED, BLACK]),
            ((5, 0), [RED, WHITE, GREEN]),
            ((10, 4), [RED, WHITE, GREEN]),
            ((0, 5), [CYAN, YELLOW, MAGENTA]),
            ((4, 10), [CYAN, YELLOW, MAGENTA]),
            ((5, 5), [WHITE, RED, CYAN]),
            ((10, 10), [WHITE, RED, CYAN]),
        ];
        for ((i, j), expected) in all {
            for (which, input) in [EMPTY_RGB, BANANA_RGB, ONION_RGB].into_iter().enumerate() {
                let mut img: Vec<f32> = (0..side * side).flat_map(|_| input).collect();
                colour_swap(&mut img, side);
                let k = (i * side + j) * 3;
                assert_eq!(
                    &img[k..k + 3],
                    &expected[which],
                    "cell ({i}, {j}) input {input:?}"
                );
            }
        }
        // Every cell of every quadrant, for one input colour.
        let mut img: Vec<f32> = (0..side * side).flat_map(|_| BANANA_RGB).collect();
        colour_swap(&mut img, side);
        for i in 0..side {
            for j in 0..side {
                let k = (i * side + j) * 3;
                let want = COLOUR_SWAP_TABLE[(i >= 5) as usize][(j >= 5) as usize][1];
                assert_eq!(&img[k..k + 3], &want);
            }
        }
    }

    #[test]
    fn colour_swap_leaves_the_agent() {
        let mut img: Vec<f32> = (0..121).flat_map(|_| EMPTY_RGB).collect();
        img[180..183].copy_from_slice(&[0.0, 0.0, 1.0]);
        colour_swap(&mut img, 11);
        assert_eq!(&img[180..183], &[0.0, 0.0, 1.0]);
    }

    #[test]
    fn green_white_swap_swaps_only_empty_and_green() {
        let mut img = [EMPTY_RGB, BANANA_RGB, ONION_RGB, [0.0, 0.0, 1.0]].concat();
        green_white_swap(&mut img);
        assert_eq!(
            img,
            [BANANA_RGB, EMPTY_RGB, ONION_RGB, [0.0, 0.0, 1.0]].concat()
        );
        green_white_swap(&mut img);
        assert_eq!(
            img,
            [EMPTY_RGB, BANANA_RGB, ONION_RGB, [0.0, 0.0, 1.0]].concat()
        );
    }

    #[test]
    fn stacking_applies_in_listed_order() {
        // Colour-Swap is positional, so it does not commute with a rotation: the order matters.
        let side = 11;
        let mut base: Vec<f32> = (0..side * side).flat_map(|_| EMPTY_RGB).collect();
        base[0..3].copy_from_slice(&BANANA_RGB); // one banana at (0, 0)
        let mut scratch = vec![0.0; base.len()];

        let mut swap_then_rotate = ShiftState::identity();
        swap_then_rotate.push(&ShiftKind::ColourSwap, 1.0);
        swap_then_rotate.push(&ShiftKind::Rotation { quarter_turns: 2 }, 1.0);
        let mut a = base.clone();
        swap_then_rotate.transform_image(&mut a, side, &mut scratch);

        let mut rotate_then_swap = ShiftState::identity();
        rotate_then_swap.push(&ShiftKind::Rotation { quarter_turns: 2 }, 1.0);
        rotate_then_swap.push(&ShiftKind::ColourSwap, 1.0);
        let mut b = base.clone();
        rotate_then_swap.transform_image(&mut b, side, &mut scratch);

        // Swap first: the banana at (0, 0) turns red, then moves to (10, 10).
        assert_eq!(&a[120 * 3..121 * 3], &RED);
        // Rotate first: the banana lands at (10, 10), then turns red by the [5:, 5:] rule.
        assert_eq!(&b[120 * 3..121 * 3], &RED);
        // Empty cells tell them apart: (0, 0) is empty in both inputs to the swap's last step.
        assert_eq!(
            &a[0..3],
            &WHITE,
            "empty in [5:, 5:] became white, then moved to (0, 0)"
        );
        assert_eq!(
            &b[0..3],
            &GREEN,
            "rotated first, (0, 0) is empty in [:5, :5]: green"
        );
    }

    #[test]
    fn reward_inversions_multiply_and_interpolate() {
        let mut s = ShiftState::identity();
        s.push(&ShiftKind::RewardInversion, 1.0);
        assert_eq!(s.reward_weight(), -1.0);
        s.push(&ShiftKind::RewardInversion, 1.0);
        assert_eq!(s.reward_weight(), 1.0, "two inversions cancel");
        let mut s = ShiftState::identity();
        s.push(&ShiftKind::RewardInversion, 0.5);
        assert_eq!(s.reward_weight(), 0.0);
        s.push(&ShiftKind::RewardInversion, 0.0);
        assert_eq!(s.reward_weight(), 0.0);
    }

    #[test]
    fn cartpole_targets_interpolate_in_order() {
        let base = CartPoleParams {
            force_mag: 20.0,
            ..Default::default()
        };
        let to5 = CartPoleTargets {
            force_mag: Some(5.0),
            ..Default::default()
        };
        let mut s = ShiftState::identity();
        s.push(&ShiftKind::CartPoleParams(to5), 0.5);
        assert_eq!(s.cartpole_params(&base).force_mag, 12.5);
        assert_eq!(s.cartpole_params(&base).cart_mass, 1.0);
        let heavy = CartPoleTargets {
            cart_mass: Some(2.0),
            force_mag: Some(-10.0),
            ..Default::default()
        };
        s.push(&ShiftKind::CartPoleParams(heavy), 1.0);
        let p = s.cartpole_params(&base);
        assert_eq!(
            (p.cart_mass, p.force_mag, p.pole_half_length),
            (2.0, -10.0, 0.5)
        );
    }

    #[test]
    fn bad_targets_and_wrong_worlds_are_errors() {
        let none = CartPoleTargets::default();
        assert_eq!(ShiftKind::cartpole_params(none), Err(ShiftError::NoTarget));
        let neg = CartPoleTargets {
            pole_half_length: Some(-1.0),
            ..Default::default()
        };
        assert!(matches!(
            ShiftKind::cartpole_params(neg),
            Err(ShiftError::BadTarget(
                crate::cartpole::CartPoleParamError::OutOfRange {
                    field: "pole_half_length",
                    ..
                }
            ))
        ));
        assert!(
            ShiftKind::ColourSwap
                .check_world(WorldKind::CartPole)
                .is_err()
        );
        assert!(
            ShiftKind::ColourSwap
                .check_world(WorldKind::JellyBean)
                .is_ok()
        );
    }
}
