"""Sweeps: presets (grids of trials), trial planning and the local and Ray runners."""
