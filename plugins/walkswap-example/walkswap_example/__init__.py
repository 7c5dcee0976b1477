"""An example walkswap plugin distribution: the ``temporal-mean`` background model."""

from walkswap_example.temporal_mean import TemporalMeanBackground

__all__ = ["TemporalMeanBackground"]
