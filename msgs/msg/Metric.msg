# One named scalar, e.g. name "rollout/reward_mean", value 0.12.
string name
float64 value
