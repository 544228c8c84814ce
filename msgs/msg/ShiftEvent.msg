# A shift that took effect: from environment step `step` on, `shift` holds with `intensity`.

string SOURCE_SCHEDULE="schedule"
string SOURCE_INJECTED="injected"

# Simulation time of the step (sim time seconds = environment step, as on /clock).
builtin_interfaces/Time stamp
# First environment step at which the new state holds.
uint64 step
# Name of the scheduled shift, or "injected/<request_id>".
string name
ShiftSpec shift
# 0 = not applied, 1 = fully applied, in between for gradual schedules.
float64 intensity
# One of the SOURCE_* values above.
string source
# For injected shifts, the ShiftCommand's request_id; empty otherwise.
string request_id
