"""Advisory core: the non-optimal MTLA (`mtla.py`) and, later, the NMPC; pure, no Zenoh."""
