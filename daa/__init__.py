"""The daa application: the edge where the pure layers meet clocks, files and networks."""

__version__ = "0.1.0"
