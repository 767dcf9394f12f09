# Eq. 95: the minimum rod slenderness that keeps the activation utilisation of an elastica
# semi-wave at 0.3, vs the inflexion angle, for several cross-section shapes (E = 30 GPa,
# fu = 400 MPa).  Exact root of the quadratic in 1/lambda.
name: eq95
base:
  kind: analytical
  fixed: {E: 30 GPa, fu: 400 MPa, utilisation_limit: 0.3}
parameters:
  - {name: inflexion_angle, start: 0.002, stop: 0.6, num: 150}
  - {name: shape_factor, values: [0.25, 0.3125, 0.333, 0.5]}
record: [min_rod_slenderness]
figures:
  - file: eq95_min_slenderness_vs_inflexion.png
    kind: lines
    x: inflexion_angle
    y: min_rod_slenderness
    family: shape_factor
    title: "Eq. 95: minimum rod slenderness for an activation utilisation of 0.3"
