"""Slave Colpitts oscillator node: advances eq. (2) with the control input held over the step."""
