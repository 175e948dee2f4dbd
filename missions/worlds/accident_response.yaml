# Indoor hall for the handover mission: pick up at the hospital, deliver at the accident.
# The vehicle flies at 1.5 m; the ceiling is 5 m. North is the long axis of the hall.
name: accident_response
environment: indoor
floor: tiles
arena:
  north_min: -2.0
  north_max: 28.0
  east_min: -10.0
  east_max: 10.0
  ceiling_m: 5.0
home_ned: [0.0, 0.0, 0.0]
sites:
  hospital: [6.0, -6.0]      # where the vehicle goes to look for the doctor
  accident: [19.0, 5.0]      # where the vehicle goes to look for the victim
obstacles:
  - type: box                # reception desk near the hospital corner
    centre_ne: [4.0, -8.6]
    size_m: [2.4, 0.8, 1.1]
    colour_rgb: [150, 110, 80]
  - type: cylinder           # a pillar of the hall
    centre_ne: [9.0, 2.5]
    radius_m: 0.35
    height_m: 5.0
    colour_rgb: [190, 190, 185]
  - type: box                # a partition wall between the two sites
    centre_ne: [13.0, 0.5]
    size_m: [0.3, 6.0, 2.4]
    colour_rgb: [200, 205, 215]
  - type: cylinder           # another pillar
    centre_ne: [16.0, -4.0]
    radius_m: 0.35
    height_m: 5.0
    colour_rgb: [190, 190, 185]
  - type: box                # a stack of crates on the way to the accident
    centre_ne: [17.0, 2.0]
    size_m: [1.2, 1.2, 1.0]
    yaw_deg: 20
    colour_rgb: [170, 130, 70]
  - type: box                # an overturned cart at the accident
    centre_ne: [21.5, 3.0]
    size_m: [1.6, 0.9, 0.7]
    yaw_deg: -35
    colour_rgb: [60, 90, 160]
people:
  - name: doctor
    role: doctor
    position_ned: [8.5, -6.5]
    heading_deg: 180           # facing back towards home
    height_m: 1.72
    shirt_rgb: [235, 240, 245]   # white coat
    trousers_rgb: [40, 60, 110]
  - name: victim
    role: victim
    position_ned: [22.0, 6.0]
    heading_deg: 200
    height_m: 1.68
    shirt_rgb: [200, 60, 40]
    trousers_rgb: [70, 70, 75]
