"""GRASPTrack Viewer: the visual debugger around the tracker library (`tracker`): the `grasp-viewer` command
line, Rerun recordings of every intermediate, and the triage of identity switches. Its wings are listed
in the README's layout section, from the command line down."""
