# A request to apply a shift now or at a chosen step (sent to <ns>/shift/inject).
# The scheduler answers every command with a CommandResult carrying the same request_id.

# Chosen by the sender; echoed in the CommandResult and in the resulting ShiftEvents.
string request_id
# The world the sender believes the run uses ("jellybean" or "cartpole"); empty accepts any.
string world
ShiftSpec shift
# Environment step at which the shift takes effect; 0 means the next step the scheduler can
# still guarantee. A step that has already passed is rejected.
uint64 at_step
# How many steps the shift stays applied; 0 keeps it until the end of the run.
uint64 duration_steps
