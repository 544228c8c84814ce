# One shift of a schedule: what changes (shift) and when (schedule_kind with its step fields).
# Every step below is an environment step (0-based global counter, never reset).

string SCHEDULE_TOGGLE="toggle"
string SCHEDULE_ONCE="once"
string SCHEDULE_WINDOW="window"
string SCHEDULE_GRADUAL="gradual"
string SCHEDULE_SAWTOOTH="sawtooth"

# A name for logs and plots, e.g. "colour_swap"; unique within its schedule.
string name
ShiftSpec shift
# toggle:   off on [0, p), on on [p, 2p), off on [2p, 3p), ...       (p = period_steps)
# once:     on from start_step on
# window:   on for start_step <= t < end_step
# gradual:  intensity rises linearly 0 -> 1 over [0, p), falls 1 -> 0 over [p, 2p), repeats
# sawtooth: intensity rises linearly 0 -> 1 over [kp, (k+1)p), then drops back to 0
string schedule_kind
uint64 period_steps
uint64 start_step
uint64 end_step
