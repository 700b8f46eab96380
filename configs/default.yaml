# headfit default configuration: every option of every stage, with its
# default. A user file given with --config overrides these; --set
# stage.key=value overrides both. Unknown keys and wrong types are errors.

# ---- model (owned by models/) ----
model:
  # LAD: apply Head Size as a bone scale about the mHead pivot (spec step 5).
  lad_head_size_bone_scale: false
  # LAD: expose expression parameters (Express_*, Lipsync, Blink) for fitting.
  lad_include_expressions: false
  # LAD: avatar sex, a fixed choice that is not fitted: "female" or "male".
  lad_sex: "female"
  # Black-box models: seconds before one generator run is killed.
  command_timeout_s: 60.0
# ---- end model ----

# ---- ingest (owned by pipeline/) ----
ingest:
  # Fewer readable images than this is an error.
  min_images: 2
  # Images larger than this many pixels (width * height) are rejected.
  max_pixels: 100000000
  # Sensor width in mm used to convert an EXIF focal length to pixels when
  # the photo does not say (0 = unknown: only a 35 mm equivalent is used).
  sensor_width_mm: 0.0
# ---- end ingest ----

# ---- landmarks (owned by calibration/) ----
landmarks:
  # auto | dlib | file | truth
  backend: "auto"
# ---- end landmarks ----

# ---- reconstruct (owned by calibration/) ----
reconstruct:
  # Path or name of the COLMAP executable.
  colmap: "colmap"
# ---- end reconstruct ----

# ---- calibrate (owned by calibration/) ----
calibrate:
  # Weight of the 3D landmark term in the non-rigid step.
  landmark_weight: 1.0
# ---- end calibrate ----

# ---- fit (owned by fitting/) ----
fit:
  # Solver: "ceres" (IRLS, bounded Ceres inner solves; default), "irls" (IRLS
  # with a dedicated active-set inner solve) or "gd" (projected gradient descent).
  solver: "ceres"
  # phi_i: "count" (1/m_i, m_i = params moving vertex i), "none" (1) or
  # "jacobian" (inverse Jacobian row norm, median 1).
  phi: "count"
  # A param moves a vertex when its full-range displacement exceeds this
  # fraction of the base mesh's bounding-box diagonal.
  phi_threshold: 1.0e-4
  # nu_i from the model's importance data (false: uniform nu = 1).
  use_importance: true
  # Estimate rotation + translation of C jointly with alpha.
  estimate_pose: false
  # With estimate_pose: also estimate a uniform scale (flags scale-like params).
  estimate_scale: false
  # Outer iterations of ceres/irls (one linearisation + bounded inner solve each).
  max_iterations: 200
  # ceres/irls stop when the relative loss decrease falls below this ...
  function_tolerance: 1.0e-10
  # ... and the largest parameter change falls below this.
  parameter_tolerance: 1.0e-9
  # Floor of |r_i| in the IRLS weights, fraction of the bounding-box diagonal.
  irls_delta: 1.0e-9
  # gd: maximum number of iterations.
  gd_max_iterations: 20000
  # gd: stop when the relative loss decrease of an iteration falls below this.
  gd_function_tolerance: 1.0e-12
  # Black box: forward-difference step in alpha of the K+1 linearisation probes.
  blackbox_probe_step: 1.0e-3
  # Black box: IRLS iterations on the linearisation between real model calls.
  blackbox_inner_iterations: 30
  # Black box: maximum number of model evaluations (calls of the generator).
  blackbox_max_evaluations: 5000
  # Identifiability: |cosine| of weighted target columns above this is flagged.
  duplicate_cosine: 0.99
  # Identifiability: alpha closer than this to 0 or 1 is flagged at_bound.
  bound_tolerance: 1.0e-6
# ---- end fit ----

# ---- report (owned by pipeline/) ----
report:
  # Width in pixels of the report's photo images (photos are scaled down to it).
  image_width: 800
  # Number of views around the head for the residual heat maps.
  heatmap_views: 4
  # Residual (model units) drawn as full red; 0 = the 95th percentile.
  heatmap_max: 0.0
# ---- end report ----
