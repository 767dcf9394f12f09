# figures-only (slow design diagram: run by `make figures`)
# Thesis Figs. 77-78 (section 7.2.4): 4.90 m GFRP rod (E = 35 GPa, fu = 500 MPa, CHS Di/De = 0.86
# as the prototype's 50 x 3.5 mm), hm = 0.5 m, hq/hm = 0.5..1, f/a = 6 %, lambda = 1.5 and 3;
# cables (E = 105 GPa, fus = 1570 MPa) sized to 10 % of fus after activation.
# hq/hm = 1 is left out: from the straight start the three tips are aligned and the midspan tip has no
# transverse stiffness (the activation path starts at a mechanism).
#  Fig. 77: axial forces in the deviators after activation (quarter / midspan);
#  Fig. 78: L/v at midspan under the frequent load (0.4 x 5 kN/m^2 on 10 % of L).
name: fig77_78
chunk_size: 4
base:
  kind: tied_arch
  fixed:
    rod_length: 4.9 m
    hm: 0.5 m
    rise_to_span: 0.06
    rod_Di_over_De: 0.86
    rod_E: 35 GPa
    rod_fu: 500 MPa
    cable_E: 105 GPa
    cable_fu: 1570 MPa
    cable_activation_stress_ratio: 0.1
parameters:
  - {name: rod_slenderness, values: [1.5, 3.0]}
  - {name: hq_over_hm, start: 0.5, stop: 0.95, num: 10}
record: [deviator_quarter_over_T0, deviator_midspan_over_T0, deviator_force_ratio, deviator_compression_quarter, deviator_compression_midspan, span_over_deflection,
         deflection_sls_midspan, cable_diameter_used, activation_stress_ratio]
figures:
  - file: fig77_deviator_forces_vs_hq_hm.png
    kind: lines
    x: hq_over_hm
    y: [deviator_quarter_over_T0, deviator_midspan_over_T0]
    family: rod_slenderness
    title: "Fig. 77: deviator compressions after activation over T0 (f/a = 6 %)"
  - file: fig78_span_over_deflection_vs_hq_hm.png
    kind: lines
    x: hq_over_hm
    y: span_over_deflection
    family: rod_slenderness
    title: "Fig. 78: L/v at midspan under the frequent load"
