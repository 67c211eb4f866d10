# A straight, level designed tunnel axis (DTA), 100 m. Frame `tunnel` (REP-103): x forward at
# the start, y left, z up; stations (chainage) in m. Format: docs/STEERING.md.
name: straight
description: straight and level, 100 m
min_radius: 250.0
horizontal:
  start: {station: 0.0, x: 0.0, y: 0.0, bearing: 0.0}
  elements:
    - {type: line, station: 0.0, length: 100.0}
vertical:
  start: {station: 0.0, elevation: 0.0, grade: 0.0}
  elements:
    - {type: line, station: 0.0, length: 100.0}
