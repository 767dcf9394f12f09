# Thesis Fig. 41: influence of the material ratio fu/E on the semi-wave utilisation (eq. 94),
# rectangle Psi = 0.33.  fu/E is a plain ratio here: the thesis quotes it in MPa/GPa (x 1000),
# e.g. fu/E > 2.5 MPa/GPa for bending-active materials, > 10 for GFRP (400 MPa / 30 GPa = 13.3).
name: fig41
base:
  kind: analytical
  fixed: {shape_factor: 0.33}
parameters:
  - {name: inflexion_angle, start: 0.002, stop: 0.4, num: 100}
  - {name: fu_over_E, values: [0.0025, 0.005, 0.01, 0.01333, 0.02]}
  - {name: rod_slenderness, values: [0.5, 1.0, 2.0, 3.0]}
record: [utilisation]
figures:
  - file: fig41_utilisation_fu_over_E.png
    kind: lines
    x: inflexion_angle
    y: utilisation
    family: fu_over_E
    panels: rod_slenderness
    title: "Fig. 41: influence of fu/E (Ψ = 0.33)"
