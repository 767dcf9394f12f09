# Thesis Fig. 40: share of the axial term in the semi-wave utilisation (eq. 94), rectangle
# Psi = 0.33, E = 30 GPa, fu = 400 MPa.  Low theta0: axial dominates; larger curvature: bending.
name: fig40
base:
  kind: analytical
  fixed: {shape_factor: 0.33, E: 30 GPa, fu: 400 MPa}
parameters:
  # log-spaced: the figure has a log x axis; 150 linear steps of 0.01 rad would draw the first decade
  # (0.001-0.011 rad) as one straight segment, the kink at 0.011 rad of the earlier figure
  - {name: inflexion_angle, start: 0.001, stop: 1.5, num: 150, scale: log}
  - {name: rod_slenderness, values: [0.2, 0.5, 1.0, 1.5, 2.0, 2.5]}
record: [axial_share, utilisation, axial_term, bending_term]
figures:
  - file: fig40_axial_share.png
    kind: lines
    x: inflexion_angle
    y: axial_share
    family: rod_slenderness
    log_x: true
    title: "Fig. 40: share of the axial term (Ψ = 0.33, E = 30 GPa, fu = 400 MPa)"
