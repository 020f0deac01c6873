"""Many runs at once: a sweep's jobs and rows (jobs), where they run (backends: a process pool or Ray),
parameter searches (searches), the depth-noise study (depth_noise), and the diff of every sequence of a
split with its index report (split_diff, split_report)."""
