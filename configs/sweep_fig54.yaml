# figures-only (slow design diagram: run by `make figures`)
# Thesis Fig. 54 (section 5.5): design diagram of the example: 10 m GFRP rod, hm = 1 m (0.1 L),
# hq/hm = 0.75, f/a <= 5 %, frequent-load deflection <= L/500, 5 kN/m^2 service load, the materials
# of section 5.4; cable-to-rod slenderness 5 and 15.  The feasible region is where every limit holds.
# Thesis result: lambda ~ 1 with lambda_c/lambda = 15 -> CHS 190 x 9.5 mm, wire rope d = 20 mm.
name: fig54
chunk_size: 8
base:
  kind: tied_arch
  fixed:
    rod_length: 10 m
    hm: 1 m
    hq_over_hm: 0.75
    rod_Di_over_De: 0.9
    rod_E: 30 GPa
    rod_fu: 500 MPa
    cable_E: 110 GPa
    cable_fu: 1570 MPa
parameters:
  - {name: cable_to_rod_slenderness, values: [5, 15]}
  - {name: rod_slenderness, start: 0.5, stop: 2.5, num: 17}
  - {name: rise_to_span, start: 0.01, stop: 0.08, num: 15}
record: [activation_stress_ratio, cable_stress_ratio_activation_min, cable_stress_ratio_sls_max,
         span_over_deflection, uls_utilisation, rise_to_span_achieved, rod_De, rod_Di, cable_diameter_used]
limits:
  rise_to_span_achieved: {max: 0.05, label: "f/a <= 5 %"}
  span_over_deflection: {min: 500, label: "v <= L/500"}
  cable_stress_ratio_activation_min: {min: 0.1, label: "cable >= 10 % fus (activation)"}
  cable_stress_ratio_sls_max: {max: 0.7, label: "cable <= 70 % fus (SLS)"}
  uls_utilisation: {max: 1.0, label: "ULS utilisation <= 1"}
figures:
  - file: fig54_design_diagram.png
    kind: contour
    x: rod_slenderness
    y: rise_to_span
    panels: cable_to_rod_slenderness
    shade:
      - {limits: [span_over_deflection], label: "v <= L/500", color: tab:blue}
      - {limits: [cable_stress_ratio_activation_min, cable_stress_ratio_sls_max], label: "cable 10-70 % fus", color: tab:orange}
      - {limits: [uls_utilisation], label: "ULS <= 1", color: tab:green}
      - {limits: [rise_to_span_achieved, span_over_deflection, cable_stress_ratio_activation_min,
                  cable_stress_ratio_sls_max, uls_utilisation], label: "all (f/a <= 5 %)", color: darkred}
    title: "Fig. 54: design diagram, 10 m rod, hm = 1 m"
