"""What every command leans on and nothing else owns: Ctrl-C held at safe points and its exit code
(interrupts), progress bars and slow-step notes on stderr (progress), output files written atomically with
one-line errors (output_files)."""
