# The full shift plan of a run, as the shift scheduler holds it (published transient-local, so a
# late subscriber gets the current plan). Shifts are applied in this order at every step.

# Run namespace, e.g. "/demo/1".
string run
# Name of the world the plan is for ("jellybean" or "cartpole").
string world
ScheduledShift[] shifts
