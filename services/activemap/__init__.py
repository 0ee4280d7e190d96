"""The active map (paper, section Setup Description, Table INP_TL): static road data, validated
SPaT with staleness, friction per road cell from smart tyres, and dynamic speed limits.

Pure cores (`clock`, `spat`, `friction`, `limits`, `core`), SQLite persistence (`store`), and a
thin Zenoh service (`service`, `main`: `tla activemap`).
"""
