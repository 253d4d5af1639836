"""One module per ``frog`` subcommand; each has ``register(app)``."""
