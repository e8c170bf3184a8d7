"""Inter-POMDP: interleaved two-level POMDP planning for multi-object search in unknown houses."""

__version__ = "0.1.0"
