"""One run of the tracker over a sequence: what it is asked to be as plain data (choices, config_fields),
the perception providers built from those choices, the run service (perception -> tracker -> sinks ->
results, evaluation; service.RunRequest, service.track) and what a run prints (console). No Typer: sweep
workers import this wing."""
