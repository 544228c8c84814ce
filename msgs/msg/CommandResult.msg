# The answer to a ShiftCommand.

# The ShiftCommand's request_id.
string request_id
bool accepted
# Accepted: the environment step at which the shift takes effect. Rejected: 0.
uint64 effective_step
# Rejected: why, naming the field, the value and what was expected. Accepted: empty.
string reason
