"""fleetsim's version: one place, importable without loading anything else."""

__version__ = "0.1.0"
