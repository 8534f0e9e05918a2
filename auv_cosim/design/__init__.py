"""Design-time tools (numpy/scipy): controller gains for a plane, within the fins.

- rule: the design of one plane by one rule for every controller (sliding surface, K, signDO K1,
  UDE tau and K2, STA K3 and K4, the LQI baseline's gains) with its fin budget and verdict:
  ``plane_design(plane="diving", current="fast2", current_scale=0.025, uncertainty=0.2)``, or
  ``auv-cosim design --plane diving --current fast2 --current-scale 0.025 --uncertainty 0.2``;
- simulation: the verdict's simulation of every designed controller on the worst-case plant with the fin's
  stop, rate limit and lag (``simulated_design(...)``: what ``auv-cosim design`` prints and writes);
- parameter_set: the design as an SSP 1.0 .ssv, and bind() to put it into a system of the table;
- text: the printout of ``auv-cosim design``;
- surface (pole placement in regular form S b = 1), loops (phase margins at the fin input),
  bounds (peaks of what a rate-, acceleration- and jerk-limited reference needs), linear
  (transfer polynomials): the pieces of the rule;
- lqi: the LQI baseline's gains by continuous LQR with Bryson's weights;
- errors: DesignError, which ``auv-cosim design`` turns into exit code 2.
"""
