"""The PPO family for multi-agent driving (to be documented: data flow of one update)."""
