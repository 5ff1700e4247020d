# A route with two bridges (docs/vehicles.md, "Routes"). Positions are metres along the route from
# the start marker, in the odometry's frame (the tire-count distance the vans publish).
name: example_road
frame: route
bridges:
  - id: A
    name: Mill stream culvert
    start: 20.0
    length: 30.0
    modes: 3
  - id: B
    name: River crossing
    start: 120.0
    length: 30.0
    modes: 3
    # baseline: baselines/B.json   # optional, relative to this file; default: sine shapes
