# Find the doctor behind a waist-high crate and approach to the stand-off.
name: crate
world: ../worlds/crate.yaml
vehicle: {altitude_m: 1.5, speed_mps: 0.4}
perception: {detector: oracle}
steps:
  - takeoff
  - goto: clinic
  - find: {role: doctor, near: clinic, timeout_s: 60}
  - approach: {target: doctor, timeout_s: 90}
  - rtl
