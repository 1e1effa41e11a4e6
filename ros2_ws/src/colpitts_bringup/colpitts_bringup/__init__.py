"""Launcher (layouts, supervisor, run logs, status line) and parameter command of the Colpitts synchronisation graph."""
