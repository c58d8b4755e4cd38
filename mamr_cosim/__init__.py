"""mamr-cosim: FMI co-simulation of sliding mode parking control for the MAMR."""
