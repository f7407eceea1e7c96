# The whole method on the bundled dataset (data/demo: `svgpipe synth paper-eq14` with Fluent warts
# and measurement noise; see data/demo/README.md). Paths are relative to this file.
pipeline: gust-svg
data: ../data/demo
output: ../runs/demo
seed: 0
executor: processes:2           # or local, dask, dask:tcp://scheduler:8786 (README: which executor)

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
  method: savitzky-golay        # or finite-difference, spectral, pysindy:<Name>, derivative:<Name>, or auto:
  window: 11                    #   auto scores candidate methods by sindy-grid's criterion (its own small
  order: 3                      #   grid; settings under auto:, e.g. auto: {candidates: [...]})

library:
  degree: 1                     # Theta = [X, U]: dC_L, dC_M and the eight Eq. 13 inputs
  formulation: integral         # dC ~ running integrals of Theta (README: the default); derivative: the paper's dC'/dt ~ Theta
  indicial: fixed               # Jones' Wagner, Sears-Sparks' Kuessner; fit: fitted to the data in sindy-grid

sindy-grid:
  threshold: {logspace: [-4, 1, 26]}
  alpha: {logspace: [-8, 0, 17]}
  normalize_columns: [false, true]
  per_equation: true            # a threshold per equation (threshold_CL x threshold_CM)
  per_equation_alpha: true      # and an alpha per equation (README "Parsimony under model-form error")
  folds: 2
  eval_fraction: 0.13
  criterion: bic-eff            # BIC with effective samples per state (README); eq11: AIC-hat as printed
  parsimony: one-se-feedback    # a load feedback must beat the criterion's spread over eval cases (README); min
  bags: 100                     # bagged refits over cases: coefficient intervals, inclusion, bands; 0: none

lpv:
  scheduling: auto              # scheduling signals, input u and scheduled blocks chosen by the data (issue 14);
                                #   paper: Eq. 18 as printed, p = u = z_K(theta_SVG), every block scheduled
  states: auto                  # hidden states chosen from sweep by the criterion; or a number (the paper: 2)
  sweep: [1, 2, 3, 4]           #   searched in this order, until a state count does not improve the criterion
  criterion: bic-eff            # BIC with effective samples; aic-eff, cv (leave one schedule out), eq11, eq11-cv
  holdout: [svg_step45]         # SVG cases kept for the coupled-ROM validation only
