//! Hand-written policies that need no learning: baselines, demos and test drivers. They act on
//! what the agent sees (the shifted observation), so a shift fools them as it fools a network.

use lifelong_numerics::rng::Xoshiro256PlusPlus;

/// Uniformly random actions.
#[derive(Debug, Clone)]
pub struct RandomPolicy {
    rng: Xoshiro256PlusPlus,
    n_actions: u64,
}

impl RandomPolicy {
    /// A policy over `n_actions` actions (> 0).
    pub fn new(n_actions: usize, seed: u64) -> Self {
        assert!(n_actions > 0, "a policy needs at least one action");
        RandomPolicy {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            n_actions: n_actions as u64,
        }
    }

    /// The next action.
    pub fn act(&mut self) -> usize {
        self.rng.below(self.n_actions) as usize
    }
}

/// JellyBean: walks to the nearest green cell in view (what a banana looks like unshifted),
/// exploring forward when none is visible, with a little randomness so it never loops.
/// In the stationary world it collects far more bananas than onions; under a reward inversion
/// it keeps collecting bananas and its reward turns negative; under a colour swap it chases
/// whatever now looks green.
#[derive(Debug, Clone)]
pub struct GreenSeeker {
    rng: Xoshiro256PlusPlus,
    side: usize,
    /// Probability of a random action.
    pub epsilon: f64,
}

impl GreenSeeker {
    /// A seeker for views of `side` x `side` cells.
    pub fn new(side: usize, seed: u64) -> Self {
        GreenSeeker {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            side,
            epsilon: 0.05,
        }
    }

    /// The action for observation `obs` (side x side x 3, as `JellyBean::observe` writes it).
    pub fn act(&mut self, obs: &[f32]) -> usize {
        const FORWARD: usize = 0;
        const LEFT: usize = 1;
        const RIGHT: usize = 2;
        if self.rng.next_f64() < self.epsilon {
            return self.rng.below(3) as usize;
        }
        let r = (self.side / 2) as i64;
        let mut best: Option<(i64, i64, i64)> = None;
        for (k, pixel) in obs.chunks_exact(3).enumerate() {
            if pixel != [0.0, 1.0, 0.0] {
                continue;
            }
            // di: to the right (+) or left (-); dj: ahead (+) or behind (-).
            let di = (k / self.side) as i64 - r;
            let dj = (k % self.side) as i64 - r;
            // Steps to reach it: turns plus moves.
            let cost = di.abs() + dj.abs() + if dj > 0 { (di != 0) as i64 } else { 2 };
            if best.is_none_or(|(c, ..)| cost < c) {
                best = Some((cost, di, dj));
            }
        }
        match best {
            Some((_, 0, dj)) if dj > 0 => FORWARD,
            Some((_, di, dj)) if dj > 0 && di.abs() <= dj => FORWARD,
            Some((_, di, _)) if di < 0 => LEFT,
            Some((_, di, _)) if di > 0 => RIGHT,
            Some(_) => LEFT, // straight behind
            None => {
                if self.rng.next_f64() < 0.8 {
                    FORWARD
                } else {
                    LEFT + self.rng.below(2) as usize
                }
            }
        }
    }
}

/// CartPole: a proportional-derivative controller on the pole angle and the cart position,
/// pushing the way that rights the pole. It assumes action 1 pushes right; an inverted force
/// turns its every correction into a push the wrong way, and the pole falls.
#[derive(Debug, Clone, Default)]
pub struct PoleBalancer;

impl PoleBalancer {
    /// The action for observation `[x, x_dot, theta, theta_dot]`.
    pub fn act(&self, obs: &[f32]) -> usize {
        let (x, x_dot, theta, theta_dot) =
            (obs[0] as f64, obs[1] as f64, obs[2] as f64, obs[3] as f64);
        // theta is in [0, 2 pi); the signed angle from upright is in (-pi, pi].
        let signed = if theta > std::f64::consts::PI {
            theta - std::f64::consts::TAU
        } else {
            theta
        };
        let push = 10.0 * signed + 2.0 * theta_dot + 0.1 * x + 0.3 * x_dot;
        (push > 0.0) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cartpole::{CartPole, CartPoleParams, Push};
    use crate::jellybean::{Action, JellyBean, JellyBeanConfig};

    #[test]
    fn seeker_collects_mostly_bananas_and_beats_random() {
        let mut world = JellyBean::new(JellyBeanConfig::default(), 1).unwrap();
        let mut seeker = GreenSeeker::new(11, 2);
        let mut obs = vec![0.0; 363];
        for _ in 0..5000 {
            world.observe(&mut obs);
            world.step(Action::from_index(seeker.act(&obs)).unwrap());
        }
        let inv = world.inventory();
        let mut random_world = JellyBean::new(JellyBeanConfig::default(), 1).unwrap();
        let mut random = RandomPolicy::new(3, 2);
        for _ in 0..5000 {
            random_world.step(Action::from_index(random.act()).unwrap());
        }
        let rnd = random_world.inventory();
        // A random walk's reward is about 0 (the items are symmetric); the seeker's is large.
        let seeker_reward = inv.bananas as i64 - inv.onions as i64;
        let random_reward = rnd.bananas as i64 - rnd.onions as i64;
        assert!(seeker_reward > 500, "seeker: {inv:?}");
        assert!(random_reward.abs() < 100, "random: {rnd:?}");
    }

    #[test]
    fn balancer_keeps_the_pole_up_unless_the_force_is_inverted() {
        let mut obs = [0.0f32; 4];
        let mut run = |force_mag: f64| {
            let mut pole = CartPole::new(
                CartPoleParams {
                    force_mag,
                    ..Default::default()
                },
                4,
            )
            .unwrap();
            let mut total = 0.0;
            for _ in 0..2000 {
                pole.observe(&mut obs);
                total += pole.step(if PoleBalancer.act(&obs) == 1 {
                    Push::Right
                } else {
                    Push::Left
                });
            }
            (total / 2000.0, pole.pole_resets())
        };
        let (normal, normal_resets) = run(10.0);
        let (inverted, inverted_resets) = run(-10.0);
        assert!(
            normal > 0.9 && normal_resets == 0,
            "{normal} {normal_resets}"
        );
        assert!(
            inverted < 0.0 && inverted_resets > 0,
            "{inverted} {inverted_resets}"
        );
    }
}
