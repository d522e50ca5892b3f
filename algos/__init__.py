"""Learning algorithms: the A3C family (navigation) and the PPO family (driving)."""
