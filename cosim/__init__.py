"""Vehicle-bridge interaction by iterative FMI co-simulation."""

__version__ = "0.1.0"
