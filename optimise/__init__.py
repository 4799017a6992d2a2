"""Track-design optimiser and the railvib command line."""
