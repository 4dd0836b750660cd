# The seed's experiment (seed 001, §4): a 5.40 m mock fence, 3 robots (1.80 m segments), turn
# time about 6 s, visits recorded at 45, 225, 255 and 285 cm from the left end; 9 runs with
# o = 1 and 7 runs with o = 2, one steady cycle each (about 20 and 30 intervals per point).
#
#   netguide fop experiment                                  # this file, packaged
#   netguide fop experiment my.yaml                          # a copy you edited
#   netguide fop experiment --delay table:measured.csv       # your own d(x) measurements
#
# The seed did not print its robots' speed or d(x): v and the table below are a plausible
# motion model (the same values as fop-seed-delay.csv), not the seed's measurements.
length: 5.40          # m
robots: 3
velocity: 0.10        # m/s, the robots' nominal speed along the fence
turn: 6.0             # s
# d(x): none | linear:A | quadratic:A | power:A:K | table:FILE.csv (relative to this file) |
# an inline table of [distance m, extra seconds] pairs, interpolated piecewise linearly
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
points: [0.45, 2.25, 2.55, 2.85]   # m from the left end
overlaps: [1, 2]
runs: {1: 9, 2: 7}
cycles: 1             # measured cycles per run (one more is simulated before them)
noise:                # relative standard deviations, drawn per leg and per turn
  speed: 0.03
  delay: 0.2
  turn: 0.1
seed: 1
samples_per_segment: 24   # points per segment for the segment and fence-wide figures
