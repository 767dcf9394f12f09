# Issue 9: a designer's own rod. A 12 m GFRP tube (CHS 60 x 5, E = 30 GPa) bent over a 10 m chord,
# pinned at both ends (rotation about the plane normal z free; wx, wy held so that the rod cannot
# spin about its chord), started from the circular arc of its length, under a 500 N midspan load
# and its self-weight. The default solver (DR with the coupled mass, no solver block) cycled here
# until the 200 000-step limit before the peak state of its resets was found by a root search;
# now ~22 steps, the same equilibrium as Newton (tests/verification/test_dr_family.py covers the
# family: pinned / clamped, L/c 1.02-1.6, 10-200 elements, loads). Heights are signed, positive
# opposite to gravity: result.json reports branch: arch, midspan_height +2.92 m.
title: "12 m GFRP CHS 60x5, pinned over 10 m, 500 N + self-weight (issue 9)"
rods:
  - name: rod
    n_elements: 20
    length: 12 m
    geometry:
      arc: {start: [0, 0, 0], end: [10 m, 0, 0], length: 12 m, turn: cw}
    section: {shape: chs, De: 60 mm, t: 5 mm, E: 30 GPa, E_over_G: 2.6, density: 1900}
supports:
  - {at: rod.start, translation: fixed, rotation: [wx, wy]}
  - {at: rod.end, translation: fixed, rotation: [wx, wy]}
loads:
  - {at: rod.mid, force: [0, -500 N, 0]}
gravity: [0, -9.81, 0]
