# Thesis section 6.4-6.5: the optimum of the genetic algorithm (Table 28 row d): 4 m GFRP rod
# (E = 30 GPa, fu = 400 MPa), rod slenderness 1.891 with Di/De = 0.695, hm/s = 0.447, hq/hm = 0.697,
# cable-to-rod slenderness ratio 7.26, f/a = 6 %, deviators perpendicular. Utilisation at midspan as in ch. 6.
name: table28d_optimum
rod:
  length: 4 m
  section: {shape: chs_slenderness, rod_slenderness: 1.891, Di_over_De: 0.695}
  material: {E: 30 GPa, fu: 400 MPa, G: 3 GPa}   # G of pultruded GFRP (not given in the thesis)
deviators:
  positions: [1 m, 2 m, 3 m]
  lengths: [0.31156 m, 0.447 m, 0.31156 m]
cables:
  slenderness_ratio: 7.26
  E: 110 GPa
  fu: 1570 MPa
activation:
  rise_to_span: 0.06
  perpendicular: true
checks:
  deflection_ratio: 1200
  utilisation_at: midspan
  cable_min_activation: 0.05
