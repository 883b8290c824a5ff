"""The project's error for bad configuration: a value missing or out of its allowed range (exit 2)."""


class ConfigError(ValueError):
    """A configuration value is missing or out of its allowed range; the message names it."""
