# Example (not a thesis test): two GFRP tubes bent into crossing arches, rigidly joined at the
# crown, pinned at the four feet, under self-weight and a 200 N crown load. Each 4 m tube is
# straight when unstressed (rest_shape: straight) and starts as the circular arc of its length over
# the 3.6 m span; Newton finds the bending-active equilibrium.
title: "Bending-active cross arch: two GFRP tubes joined at the crown"
rods:
  - name: a
    n_elements: 16
    length: 4 m
    geometry:
      arc: {start: [0, 0, 0], end: [3.6 m, 0, 0], length: 4 m, turn: cw, normal: [0, -1, 0]}
    a2_direction: [0, 1, 0]           # in-plane bending (x-z plane) about a2 = y
    section: &gfrp {shape: chs, De: 40 mm, t: 3 mm, E: 25 GPa, G: 4 GPa, density: 1900}
  - name: b
    n_elements: 16
    length: 4 m
    geometry:
      arc: {start: [1.8 m, -1.8 m, 0], end: [1.8 m, 1.8 m, 0], length: 4 m, turn: cw, normal: [1, 0, 0]}
    a2_direction: [1, 0, 0]
    section: *gfrp
supports:
  - {at: a.start, rotation: free}
  - {at: a.end, rotation: free}
  - {at: b.start, rotation: free}
  - {at: b.end, rotation: free}
joints:
  - between: [a.mid, b.mid]           # rigid crown joint
gravity: [0, 0, -9.81]
loads:
  - at: a.mid
    force: [0, 0, -200 N]
solver:
  method: newton
  newton:
    load_steps: 2
    tol: 1.0e-10
