# Thesis Fig. 38 (section 5.2.1): utilisation ratio of elastica semi-waves (eq. 94, midspan of the
# semi-wave) vs the inflexion angle theta0, rectangle (Psi = 0.33), E = 30 GPa, fu = 400 MPa.
name: fig38
description: Utilisation ratio vs inflexion angle for several rod slenderness values (eq. 94)
base:
  kind: analytical
  fixed: {shape_factor: 0.33, E: 30 GPa, fu: 400 MPa, omega: 0}
parameters:
  - {name: inflexion_angle, start: 0.002, stop: 0.4, num: 100}
  - {name: rod_slenderness, values: [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]}
record: [utilisation, axial_term, bending_term, axial_share]
limits:
  utilisation: {max: 0.3, label: "activation limit 0.3 (eq. 95)"}
figures:
  - file: fig38_utilisation_vs_inflexion.png
    kind: lines
    x: inflexion_angle
    y: utilisation
    family: rod_slenderness
    log_y: true
    title: "Fig. 38: Ψ = 0.33, E = 30 GPa, fu = 400 MPa"
