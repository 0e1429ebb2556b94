"""Execution: the episode (plan in one engine, act in another that plays the real world),
its progress events and its report."""
