"""Backstepping synchronisation controller node: U from master and slave states, enable service, live gains."""
