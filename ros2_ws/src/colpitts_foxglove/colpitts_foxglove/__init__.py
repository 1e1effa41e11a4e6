"""Live view of the synchronisation graph in Foxglove: a WebSocket bridge node (``python -m colpitts_foxglove``)."""
