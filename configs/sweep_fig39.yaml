# Thesis Fig. 39: influence of the cross-section shape factor Psi (eq. 90) on the semi-wave
# utilisation (eq. 94); E = 30 GPa, fu = 400 MPa; one panel per rod slenderness.
name: fig39
base:
  kind: analytical
  fixed: {E: 30 GPa, fu: 400 MPa}
parameters:
  - {name: inflexion_angle, start: 0.002, stop: 0.4, num: 100}
  - {name: shape_factor, values: [0.25, 0.31, 0.333, 0.4, 0.5]}
  - {name: rod_slenderness, values: [0.5, 1.0, 2.0, 3.0]}
record: [utilisation]
figures:
  - file: fig39_utilisation_shape_factor.png
    kind: lines
    x: inflexion_angle
    y: utilisation
    family: shape_factor
    panels: rod_slenderness
    title: "Fig. 39: influence of the shape factor Ψ (E = 30 GPa, fu = 400 MPa)"
