# Progress of one node of a run, published periodically.

# Simulation time of the step (sim time seconds = environment step).
builtin_interfaces/Time stamp
# Run namespace, e.g. "/demo/1".
string run
# Node name, e.g. "env", "learner".
string node
# Environment steps this node has processed.
uint64 step
# Metric keys grouped by prefix as in Stable-Baselines3: rollout/, train/, time/.
Metric[] metrics
