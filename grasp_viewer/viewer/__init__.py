"""The Rerun viewer at a frame: the URLs and command lines that open a recording there and a served
report's links (links), the local servers that show a report beside the web viewer (serve), the Rerun
processes a command starts and stops (rerun_processes), their ports (ports), the signals that stop them
(stop_signals), and copies migrated for the installed viewer (migration)."""
