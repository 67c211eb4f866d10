# A reverse (S) curve of 300 m radius with clothoid transitions, level. Frame `tunnel`
# (REP-103): x forward at the start, y left, z up; radius > 0 curves left, .inf = straight.
# Stations in m; each element starts where the one before ends (checked to 1 mm and 1e-5 rad
# when x, y, bearing are given). Format: docs/STEERING.md.
name: s-curve-300
description: "line, clothoid 10 m, left arc R 300 m, reverse clothoid 20 m (R +300 -> -300), right arc R 300 m, clothoid 10 m, line; level"
min_radius: 250.0
horizontal:
  start: {station: 0.0, x: 0.0, y: 0.0, bearing: 0.0}
  elements:
    - {type: line, station: 0.0, length: 20.0}
    - {type: clothoid, station: 20.0, length: 10.0, radius_start: .inf, radius_end: 300.0,
       x: 20.0, y: 0.0, bearing: 0.0}
    - {type: arc, station: 30.0, length: 20.0, radius: 300.0}
    - {type: clothoid, station: 50.0, length: 20.0, radius_start: 300.0, radius_end: -300.0}
    - {type: arc, station: 70.0, length: 20.0, radius: -300.0}
    - {type: clothoid, station: 90.0, length: 10.0, radius_start: -300.0, radius_end: .inf}
    - {type: line, station: 100.0, length: 20.0}
vertical:
  start: {station: 0.0, elevation: 0.0, grade: 0.0}
  elements:
    - {type: line, station: 0.0, length: 120.0}
