# Find a victim half hidden behind a hedge in a yard; they walk off behind a bush while the
# vehicle closes in: it coasts on the last known goal and picks them up again on the far side.
name: search_and_locate
world: worlds/search_and_locate.yaml
vehicle:
  altitude_m: 1.5
  speed_mps: 0.4        # there in time to see the victim behind the hedge, before they walk off
safety:
  standoff_m: 1.0
  min_battery_pct: 30
planner:
  kind: diffusion       # the shipped model; A* on the depth floor replaces a plan that would collide
  replan_period_s: 2.0
perception:
  detector: yolo        # the shipped person detector, perception/weights/yolo11n_person.onnx
  confidence_min: 0.3
  coast_s: 12.0          # the bush hides the victim for about 8 s
  match_radius_m: 12.0   # the victim may be anywhere in the yard beyond the search area
steps:
  - takeoff
  - goto: search_area
  - find: {role: victim, near: search_area, timeout_s: 90}
  - approach: {target: victim, timeout_s: 180}
  - hold: 2
  - rtl
