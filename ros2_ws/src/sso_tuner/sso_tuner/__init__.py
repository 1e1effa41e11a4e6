"""Gain tuning of the backstepping controller: SSO, a PSO baseline, the paper's experiments."""
