# bendact prototype: the 5 m GFRP footbridge of thesis ch. 7 (sections 7.2-7.3, Fig. 81, Tables 31-37).
# Values the thesis states are marked (thesis); the others are modelling assumptions documented in the
# README section "bendact prototype" and in bendact_cli/design/prototype.py.
rod:
  length: 4.90 m                 # (thesis) continuous GFRP rods
  section: {D: 50 mm, t: 3.5 mm} # (thesis) CHS 50 x 3.5, rod slenderness 3
  material:
    E: 35 GPa                    # (thesis, Table 31)
    G: 3 GPa                     # assumption (pultruded GFRP)
    fu: 500 MPa                  # (thesis)
    gamma: 3                     # (thesis) fud = fu / 3
    density: 1900 kg/m^3         # assumption
  n_elements: 24
deviators:
  hm_vertical: 0.5 m             # (thesis) vertical projection of the midspan deviator
  hq_over_hm: 0.75               # (thesis)
widths:
  stage_a: 1.0 m                 # (thesis) rods 1 m apart at stage a
  quarters: 1.0 m                # (thesis) 1 m reached at the quarter sections (stage c-d)
  ends: 0.8 m                    # (thesis) deck width at the rod ends (stage e)
activation:
  rise_to_span: 0.06             # (thesis 7.2.4) f/a ~ 6 %, the maximum gradient; measured in each arch's plane
cables:
  E: 105 GPa                     # (thesis) 7x7 d = 4 mm
  area: 7.18 mm^2                # from the thesis's stresses: 348.2 MPa at 2.5 kN (eq. 107)
  fu: 1570 MPa                   # (thesis)
struts:
  D: 22 mm                       # (thesis) CHS 22 x 2.5 steel
  t: 2.5 mm
  E: 210 GPa
  fy: 275 MPa
  buckling_alpha: 0.49           # EN 1993-1-1 curve c (cold-formed CHS): assumption
pallets:
  count: 4                       # (thesis) four EUR pallets 1.2 x 0.8 m
  length: 1.2 m
  width: 0.8 m
  dead_load: 0.2 kN/m^2          # (thesis 7.3.2)
load_cases:                      # (thesis 7.3.3) 10 bags of 20 kg
  - {name: symmetric, pallets: [1, 2], bags: 10, bag_mass: 20 kg}
  - {name: non_symmetric, pallets: [0, 1], bags: 10, bag_mass: 20 kg}
  - {name: torsional, pallets: [1, 2], bags: 10, bag_mass: 20 kg, side: left}
diagonals: arches                # stage e: X cables in the arches' inner panels (Fig. 73a's "additional diagonal members", assumption)
layout:                          # assumptions where the thesis leaves the SOFiSTiK model open (README, Modelling)
  links_stage: d                 # quarter cable-level links inserted with the quarter struts (7.2.3: links and horizontal members together)
  link_length: cell_shape        # quarter frames = the midspan triangle cut at the quarter tips (Fig. 74, 82)
  braces: quarters+deck          # stage e braces: X struts in the deck bays (+ the quarter frames', which then carry ~nothing)
  bearings: roller               # x = L free along the span: a tied arch (pinned contradicts Tables 34-37's cable increments)
  erection_hold: until_erected   # midspan holds of Fig. 81a kept until the bearings take over
