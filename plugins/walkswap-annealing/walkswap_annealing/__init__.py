"""walkswap-annealing: an annealed particle filter matcher (entry point ``annealing``)."""

from walkswap_annealing.apf import AnnealedParticleFilter

__all__ = ["AnnealedParticleFilter"]
__version__ = "0.1.0"
