"""One thin module per command (`grasp-viewer NAME`), each exposing `register(app)`; cli.py loads the one
invoked, and no command imports another."""
