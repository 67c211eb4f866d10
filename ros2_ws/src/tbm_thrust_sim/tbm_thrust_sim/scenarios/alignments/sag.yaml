# A vertical sag curve: -2 % down, a 1000 m-radius vertical arc (concave up), +2 % up; straight
# in plan. Frame `tunnel` (REP-103): z up; grade = dz/dstation; radius > 0 concave up (sag).
# A profile element's length is its arc length in the (station, elevation) plane.
name: sag
description: "straight in plan; profile -2 % for 30 m, vertical arc R 1000 m (sag), +2 %"
min_radius: 250.0
horizontal:
  start: {station: 0.0, x: 0.0, y: 0.0, bearing: 0.0}
  elements:
    - {type: line, station: 0.0, length: 100.0}
vertical:
  start: {station: 0.0, elevation: 0.0, grade: -0.02}
  elements:
    - {type: line, station: 0.0, length: 30.006}
    - {type: arc, length: 39.995, radius: 1000.0}
    - {type: line, length: 31.0}
