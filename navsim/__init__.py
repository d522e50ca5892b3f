"""The house world: procedural houses on PyBullet and the ObjectNav Gymnasium env."""
