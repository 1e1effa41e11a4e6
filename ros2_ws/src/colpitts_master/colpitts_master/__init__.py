"""Master Colpitts oscillator node: advances eq. (3) one step per tick, publishes its state and /clock."""
