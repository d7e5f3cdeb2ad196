"""Sensor grids (work planes, facades), their statistics, files and pictures."""
