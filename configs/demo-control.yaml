# The whole method on the bundled dataset (data/demo, see data/demo/README.md) and then gust-load
# alleviation: MPC of the SVG with gust preview, designed on the identified models and judged in closed loop
# on the dataset's truth (a plant it was not designed on). Paths are relative to this file.
pipeline: gust-svg-control
data: ../data/demo
output: ../runs/demo-control
seed: 0
executor: processes:2           # the closed-loop runs of the control stage go to both cores

reference: {chord: 3.54, span: 0.708, u_inf: 70.0, rho: 1.225}   # SI; C_M about the elastic axis (50% c)
structure:
  mode: free                    # Eq. 1 coupled with the aero model in the AIC-hat simulations
  eigenvalues: {heave: [-0.619, 31.3], pitch: [-2.95, 134.0]}     # Table 3, 1/s
  x_theta: 0.2
  r2: 0.333
  mass: 50.0
  g: 9.81

ingest:
  columns: {CL: cl, CM: cm, h: heave, theta: pitch, theta_svg: svg-angle}
  units: {h: m, theta: rad, theta_svg: deg}

steady:
  source: steady-case           # C_L^0, C_M^0 from the dataset's `kind: steady` case

differentiate:
  method: savitzky-golay
  window: 11
  order: 3

library:
  degree: 1                     # Theta = [X, U]: dC_L, dC_M and the eight Eq. 13 inputs

sindy-grid:
  threshold: {logspace: [-4, 1, 26]}
  alpha: {logspace: [-8, 0, 17]}
  normalize_columns: [false, true]
  per_equation: true
  folds: 2
  eval_fraction: 0.13

lpv:
  states: 2
  sweep: [1, 2, 3, 4]
  holdout: [svg_step45]

control:
  plant: truth                  # rom: the run's coupled ROM (the design model); truth: data/demo/truth.json
  preview_distance: 30.0        # m of gust preview upstream of the leading edge (0.43 s at 70 m/s)
  preview_study: [0.0, 10.0]    # more MPC preview distances, run on the upward gusts
  horizon: 0.5                  # s; prediction grid 10 ms, decision knots every 2 grid steps
  prediction_step: 0.01
  knot_steps: 2
  weights: {dCL: 1.0, dCM: 1.0, h: 10.0, theta: 1.0, svg: 1.0e-3, svg_rate: 1.0e-5}   # per squared SI unit, per s
  limits: {theta_max_deg: 90.0, rate_max_deg_per_s: 900.0}                          # 90 deg in 0.1 s
  on_off: {threshold: 0.762, preview_distance: 0.0}   # ref. [7]: deploy while u_g > 10 % of 7.62 m/s
  estimator: filters            # or kalman (filters noisy loads and motion)
  unseen_k: [0.3, 1.5]          # evaluated besides the dataset's gust cases, both signs
  preview: {noise_std: 0.0, delay: 0.0, bandwidth: null}   # the MPC's preview sensor [m/s, s, Hz]: perfect
  turbulence:                   # closed loop in continuous turbulence too (von Karman, MIL-F-8785C low altitude):
    intensities: [moderate]     #   a SHORT evaluation, one 5 s record (3 s scored, the first 2 s fade in) at the
    duration: 5.0               #   controller's 1 ms; the full study (5 seeds x 60 s, two intensities, two plants,
    seeds: [1]                  #   robustness) is by hand: python -m bench.turbulence_study (README).
    preview_study: [{noise_std: 0.5, delay: 0.05, bandwidth: 10.0}, {delay: 0.2}]   # sigma_w 1.54 m/s, L_w 150 m
