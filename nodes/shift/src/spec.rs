//! ShiftSpec messages to and from shift kinds, with every field checked: messages come from
//! strangers (rclpy scripts, other tools) and a bad one must be refused with its reason.

use lifelong_env::shift::{CartPoleTargets, ShiftError, ShiftKind};
use lifelong_msgs::ShiftSpec;

/// A ShiftSpec that describes no valid shift.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SpecError {
    /// `kind` is not one of the known kinds.
    #[error(
        "kind is {0:?}: expected one of reward_inversion, rotation, colour_swap, gw_swap, cartpole_params"
    )]
    UnknownKind(String),
    /// The kind's parameters are out of range.
    #[error(transparent)]
    Shift(#[from] ShiftError),
}

/// The shift a ShiftSpec describes.
pub fn kind_from_spec(spec: &ShiftSpec) -> Result<ShiftKind, SpecError> {
    let target = |v: f64| if v.is_nan() { None } else { Some(v) };
    Ok(match spec.kind.as_str() {
        ShiftSpec::KIND_REWARD_INVERSION => ShiftKind::RewardInversion,
        ShiftSpec::KIND_ROTATION => ShiftKind::rotation(spec.rotation_degrees as i64)?,
        ShiftSpec::KIND_COLOUR_SWAP => ShiftKind::ColourSwap,
        ShiftSpec::KIND_GW_SWAP => ShiftKind::GreenWhiteSwap,
        ShiftSpec::KIND_CARTPOLE_PARAMS => ShiftKind::cartpole_params(CartPoleTargets {
            cart_mass: target(spec.cart_mass),
            pole_half_length: target(spec.pole_half_length),
            force_mag: target(spec.force_mag),
        })?,
        other => return Err(SpecError::UnknownKind(other.to_string())),
    })
}

/// The ShiftSpec of a shift.
pub fn spec_from_kind(kind: &ShiftKind) -> ShiftSpec {
    match *kind {
        ShiftKind::RewardInversion => ShiftSpec::reward_inversion(),
        ShiftKind::Rotation { quarter_turns } => ShiftSpec::rotation(quarter_turns as i32 * 90),
        ShiftKind::ColourSwap => ShiftSpec::colour_swap(),
        ShiftKind::GreenWhiteSwap => ShiftSpec::gw_swap(),
        ShiftKind::CartPoleParams(t) => {
            ShiftSpec::cartpole_params(t.cart_mass, t.pole_half_length, t.force_mag)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_round_trips() {
        let kinds = [
            ShiftKind::RewardInversion,
            ShiftKind::Rotation { quarter_turns: 1 },
            ShiftKind::Rotation { quarter_turns: 2 },
            ShiftKind::ColourSwap,
            ShiftKind::GreenWhiteSwap,
            ShiftKind::CartPoleParams(CartPoleTargets {
                cart_mass: Some(2.0),
                pole_half_length: Some(1.0),
                force_mag: Some(-10.0),
            }),
            ShiftKind::CartPoleParams(CartPoleTargets {
                force_mag: Some(5.0),
                ..Default::default()
            }),
        ];
        for kind in kinds {
            assert_eq!(kind_from_spec(&spec_from_kind(&kind)), Ok(kind));
        }
    }

    #[test]
    fn strangers_specs_are_refused_with_reasons() {
        let mut spec = ShiftSpec::rotation(45);
        assert_eq!(
            kind_from_spec(&spec).unwrap_err().to_string(),
            "rotation of 45 degrees: expected a multiple of 90 (..., -90, 0, 90, 180, 270, ...)"
        );
        spec.kind = "teleport".into();
        assert_eq!(
            kind_from_spec(&spec),
            Err(SpecError::UnknownKind("teleport".into()))
        );
        let inf = ShiftSpec::cartpole_params(Some(f64::INFINITY), None, None);
        assert!(
            kind_from_spec(&inf)
                .unwrap_err()
                .to_string()
                .contains("target: cart_mass is inf: expected a finite number")
        );
        let absurd = ShiftSpec::cartpole_params(None, None, Some(1e300));
        assert!(
            kind_from_spec(&absurd)
                .unwrap_err()
                .to_string()
                .contains("target: force_mag is 1e300: expected a value in [-10000, 10000]")
        );
        let nothing = ShiftSpec::cartpole_params(None, None, None);
        assert_eq!(
            kind_from_spec(&nothing),
            Err(SpecError::Shift(ShiftError::NoTarget))
        );
        // A default (all-zero) message from a careless sender.
        assert!(kind_from_spec(&ShiftSpec::default()).is_err());
    }
}
