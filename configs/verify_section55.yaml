# Thesis section 5.5 example: 10 m GFRP rod, CHS 190 x 9.5 mm, hm = 1 m (hq/hm = 0.75),
# rise-to-span 5 %, wire rope 7x19 d = 20 mm, SLS deflection limit L/500.
name: section55_example
rod:
  length: 10 m
  section: {shape: chs, De: 190 mm, t: 9.5 mm}
  material: {E: 30 GPa, fu: 500 MPa, G: 3 GPa}   # G of pultruded GFRP (not given in the thesis)
deviators:
  positions: [2.5 m, 5 m, 7.5 m]
  lengths: [0.75 m, 1.0 m, 0.75 m]
cables:
  diameter: 20 mm
  E: 110 GPa
  fu: 1570 MPa
activation:
  rise_to_span: 0.05
  perpendicular: true
checks:
  deflection_ratio: 500
