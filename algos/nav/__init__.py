"""The A3C family for object-goal navigation (to be documented: data flow of one update)."""
