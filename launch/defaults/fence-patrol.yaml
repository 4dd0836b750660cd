# Fence patrol (FOP) in one process:
#   netguide simulate launch/defaults/fence-patrol.yaml --out runs/fence-patrol
# The seed's setting (5.40 m fence, 3 robots, 6 s turns, the stand-in d(x) table of
# fop-seed.yaml), overlap 1, three measured cycles with the experiment's motion noise, visits
# recorded at the seed's sample points. The section is described in docs/fence-patrol.md.
mission: fence-patrol
seed: 1
fence_patrol:
  length: 5.40          # m
  robots: 3
  overlap: 1            # 1..robots
  velocity: 0.10        # m/s
  turn: 6.0             # s
  # none | linear:A | quadratic:A | power:A:K | table:FILE.csv (relative to this file) |
  # [[distance m, extra seconds], ...] interpolated piecewise linearly
  delay:
    - [0.36, 0.9]
    - [0.72, 1.5]
    - [1.08, 2.0]
    - [1.44, 2.6]
    - [1.80, 3.2]
    - [2.16, 4.0]
    - [2.52, 4.9]
    - [2.88, 5.9]
    - [3.24, 7.0]
    - [3.60, 8.2]
  points: [0.45, 2.25, 2.55, 2.85]   # m from the left end (default: segment middles)
  cycles: 3             # measured cycles (one more is simulated before them)
  noise: {speed: 0.03, delay: 0.2, turn: 0.1}   # leave out for the noise-free exact model
  samples_per_segment: 24
