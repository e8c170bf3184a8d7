"""Beliefs: a histogram with exact Bayes updates and a weighted particle set (both numpy)."""

from interpomdp.belief.histogram import HistogramBelief
from interpomdp.belief.particle import ParticleBelief

__all__ = ["HistogramBelief", "ParticleBelief"]
