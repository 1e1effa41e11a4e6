"""Launcher, supervisor, parameter command and recorder for the Colpitts synchronisation graph."""
