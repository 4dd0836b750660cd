# Default area-patrol simulation (netguide stp simulate): a 16x16 open grid, 4 robots from
# seeded random cells, three generated events of mixed urgency and one robot lost.
mission: area-patrol
seed: 1
grid: {width: 16, height: 16}
robots: {count: 4}
generate_events: {count: 3, seed: 1}
losses:
  - {robot: 0, time: 1500}
laps: 3
