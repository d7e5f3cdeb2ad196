"""Checks of the renderer against independent references: the benchmark, Radiance side by side,
and a CPU ray cast. Nothing else in ``render`` imports this package."""
