# One message of a link between the nodes of a run, carried over DDS when the nodes may be on
# different hosts (transport.mode dds); on one host the same messages go over iceoryx2 shared
# memory instead. Not meant for people: `data` is the link message's own encoding.

# Counts the frames of this link from 0, so a receiver notices a lost or repeated frame.
uint64 sequence
uint8[] data
