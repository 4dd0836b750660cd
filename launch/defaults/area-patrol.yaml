# Area patrol (Spanning-Tree Patrolling) in one process:
#   netguide simulate launch/defaults/area-patrol.yaml --out runs/area-patrol
# A 16x16 open grid, 4 robots from seeded random free cells (the top-level seed), three
# generated events of mixed urgency and one robot lost; a few seconds. The section takes the
# fields of `netguide stp simulate` (docs/area-patrol.md) except `mission` and `seed`.
mission: area-patrol
seed: 1
area_patrol:
  grid: {width: 16, height: 16}   # or map: FILE.map (relative to this file), costs: FILE.npz
  robots: {count: 4}              # or {positions: [[x, y], ...]}
  generate_events: {count: 3, seed: 1}
  losses:
    - {robot: 0, time: 1500}      # patrol clock: 0 when the patrol starts, after the transit
  laps: 3
