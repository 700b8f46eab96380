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
  # A landmarks file that replaces the model's own binding (for example one
  # written by `headfit model landmarks`); empty: the model's own.
  landmarks: ""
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
  # auto (annotation <photo>.pts / <photo>.landmarks.json beside a photo when
  # present, else dlib) | dlib | file (annotations required) | truth (synth's
  # truth.json in the photo folder, for tests).
  backend: "auto"
  # dlib's 68-point shape predictor (Debian package libdlib-data).
  dlib_model: "/usr/share/dlib/shape_predictor_68_face_landmarks.dat"
  # Photos are scaled up for detection until their shorter side has this many
  # pixels (dlib's detector misses faces smaller than about 80 px).
  detect_min_side_px: 480
  # Photos are scaled down for detection above this shorter side (speed).
  detect_max_side_px: 1200
  # dlib detector threshold adjustment: lower finds more, less certain faces.
  dlib_adjust_threshold: 0.0
  # Try OpenCV's profile-face cascade (and its mirror) when dlib finds no face.
  profile_fallback: true
  # The profile cascade (Debian package opencv-data).
  profile_cascade: "/usr/share/opencv4/haarcascades/haarcascade_profileface.xml"
  # When no detector finds the face, use the face box of the neighbouring
  # views (name order) with low confidence: it places the photo's face mask
  # for COLMAP and its head mask; its landmarks are a guess that
  # reconstruct's guidance replaces or drops (reconstruct.guided_landmarks).
  neighbour_fallback: true
  # Fewer photos with a face than this is an error.
  min_images_with_face: 1
  # Radius of the overlay points, as a fraction of the face box size.
  overlay_point_radius: 0.012
  # Write a head mask per photo (silhouettes/<stem>.png, GrabCut seeded by the landmarks).
  silhouette: true
  # Head masks: the crop around the head is scaled to this shorter side for the first cut.
  silhouette_working_side_px: 120
  # Head masks: GrabCut iterations at the working size.
  silhouette_iterations: 2
  # Head masks: half width (pixels) of the full-resolution band where the outline is refined.
  silhouette_band_px: 3
# ---- end landmarks ----

# ---- reconstruct (owned by calibration/) ----
reconstruct:
  # Path or name of the COLMAP executable.
  colmap: "colmap"
  # face-capture (settings that register close-up face photos: affine shape,
  # domain-size pooling, lower peak threshold, guided matching, relaxed
  # initial-pair and absolute-pose thresholds) | default (COLMAP's defaults).
  preset: "face-capture"
  # COLMAP camera model: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV.
  camera_model: "SIMPLE_RADIAL"
  # auto | true | false. auto: one shared camera when every photo has the
  # same size and the same EXIF make, model and focal length (a phone, or
  # synthetic renders), one camera per photo otherwise (a rig of several
  # cameras: sharing one registers few of its photos); when not every photo
  # registers, the mapper runs once more with the other choice and the model
  # that registers more is kept. cameras.json says which and why.
  single_camera: "auto"
  # Known-rig mode when ingest gives every photo's intrinsics and pose:
  # triangulate with the poses fixed instead of solving them.
  use_known_poses: true
  # Who matches the SIFT features: headfit (exact nearest neighbours with the
  # ratio test and cross-check, OpenCV's RANSAC on the fundamental matrix,
  # written into COLMAP's database; COLMAP's SIFT extraction split over
  # processes of one thread each, since its multi-threaded descriptors differ
  # run to run: the same photos give the same parameters) | colmap (its own
  # exhaustive matcher, with guided matching under face-capture; COLMAP 3.8's
  # CPU matching is not repeatable, so single parameters move by 0.03-0.06
  # between runs). Their accuracy was alike on nine synthetic sets.
  matcher: "headfit"
  # Keep features only inside a dilated hull of each photo's landmarks.
  use_masks: true
  # How far the mask grows beyond the landmark hull, as a fraction of the
  # hull's size (forehead, ears and hair are outside the 68 points).
  mask_dilation: 0.6
  # COLMAP SiftExtraction.max_image_size (pixels of the longer side).
  max_image_size: 3200
  # COLMAP SiftExtraction.max_num_features per photo.
  max_num_features: 8192
  # COLMAP threads (-1: all cores).
  num_threads: -1
  # COLMAP --random_seed, for repeatable runs.
  random_seed: 0
  # Fewer registered photos than this is an error.
  min_registered: 3
  # With this many photos or fewer, points seen in only two of them are
  # triangulated too (COLMAP ignores two-view tracks): 6 views 345 -> 650
  # points, param_mae 0.045 -> 0.032 over three runs. With 12 they only add
  # noise (shipped set 0.026 -> 0.044). 0 = never (calibration/README.md).
  two_view_tracks_max_photos: 8
  # Structure from motion: when the first model's triangulated landmarks
  # reproject to a median of at most this many pixels (annotated or exact
  # landmarks; a detector's are 2-3 px off), they are added to COLMAP's
  # database as tracks and the mapper runs again: skin gives few SIFT matches
  # between views far apart, and the landmarks pin the poses. 6 views: camera
  # centres 0.45 % -> 0.20 % of their distance off. 0 = off.
  landmark_tracks_max_error_px: 1.0
  # Landmarks guided by the geometry (detected landmarks only): the 3D
  # landmarks are projected into every registered view; where the detector
  # found no face, guessed one, or disagrees with the projection, the shape
  # predictor runs again in the face box the projection predicts. Points the
  # geometry does not support, and jaw points on the far side of a turned
  # head, are not used (reconstruct/landmarks.json holds what is).
  guided_landmarks: true
  # A view's detection disagrees when the median distance of its points to
  # their projections exceeds this fraction of the face's size (the larger
  # side of the projected landmarks' box); dlib's own scatter on a good
  # frontal view is about 0.02.
  guided_max_view_disagreement: 0.05
  # A point further than this fraction of the face's size from its
  # projection is dropped.
  guided_max_point_disagreement: 0.03
  # Projected landmarks a view needs before its face box is predicted.
  guided_min_projected: 20
  # A jaw point is hidden when the camera sees it at more than this angle
  # from its outward direction (degrees; the outline points face sideways).
  guided_max_jaw_view_angle_deg: 100.0
  # Extra feature_extractor options "Section.option=value"; they override the
  # preset and the options above.
  feature_extractor_args: []
  # Extra exhaustive_matcher options "Section.option=value".
  matcher_args: []
  # Extra mapper (or point_triangulator) options "Section.option=value".
  mapper_args: []
  # 3D landmarks: observations reprojecting further than this (pixels) are
  # rejected as outliers.
  landmark_max_reprojection_error_px: 8.0
  # 3D landmarks: scale of the Cauchy loss in the refinement (pixels).
  landmark_robust_loss_px: 2.0
  # 3D landmarks: detections less confident than this are not used (landmarks
  # in a face box guessed from neighbouring views have 0.25, profile 0.4).
  landmark_min_confidence: 0.3
  # 3D landmarks: a landmark needs this many agreeing views.
  landmark_min_views: 2
  # 3D landmarks: minimum angle (degrees) between the rays of its views.
  landmark_min_angle_deg: 2.0
  # Metric scale: auto (rig when poses are known, else free) | rig | ipd
  # (known interpupillary distance) | marker (a printed ArUco marker of known
  # size in the photos) | free (SfM units, left to the later stages).
  scale: "auto"
  # Interpupillary distance in mm used by scale ipd (adult mean about 63).
  ipd_mm: 63.0
  # Side length in mm of the printed marker used by scale marker.
  marker_size_mm: 50.0
  # OpenCV ArUco dictionary of the printed marker (DICT_4X4_50, DICT_6X6_250, ...).
  marker_dictionary: "DICT_4X4_50"
# ---- end reconstruct ----

# ---- calibrate (owned by calibration/) ----
calibrate:
  # With a metric reconstruction (rig, ipd, marker), hold the model-to-world
  # scale at the unit ratio; the non-rigid step then absorbs the real size.
  keep_metric_scale: true
  # Fewer triangulated landmarks bound on the model than this is an error.
  min_landmarks: 6
  # Fewer SfM points near the head than this: landmarks only, stiffest level.
  min_points: 150
  # SfM points further than this fraction of the head height from the
  # rigidly aligned O are dropped (background, shoulders, hair).
  head_gate_fraction: 0.15
  # Weight of the jaw-contour landmarks (iBUG 1-17), which follow the
  # silhouette on a turned head rather than a fixed surface point.
  contour_landmark_weight: 0.3
  # 2D landmarks further than this (pixels) from the aligned model are ignored.
  max_landmark_error_px: 40.0
  # "procrustes": C's frame is the similarity that best maps O onto the
  # deformed mesh (C differs from O as little as possible); "data": the
  # rigid step's landmark + ICP alignment.
  frame: "procrustes"
  # Stop after the rigid step (C = aligned O), for debugging.
  rigid_only: false
  # Landmark RANSAC inlier threshold, fraction of the landmarks' extent.
  landmark_inlier_fraction: 0.08
  # Landmark RANSAC hypotheses (3-point samples).
  ransac_iterations: 300
  # Point-to-plane ICP iterations of the rigid refinement.
  icp_iterations: 30
  # ICP ignores points further than this fraction of the head height.
  icp_gate_fraction: 0.06
  # ICP keeps this fraction of the gated pairs (smallest residuals).
  icp_trim_fraction: 0.8
  # ICP weight of all landmark pairs together relative to all point pairs.
  icp_landmark_weight: 0.5
  # Non-rigid parametrisation: "displacement" (one global affine map, then a
  # 3-vector per vertex with a membrane stiffness: an N x N system shared by
  # x, y, z; ~5x faster and as accurate or better on the synthetic sets) or
  # "affine" (Amberg's 4x3 map per vertex, a 4N x 4N system).
  deformation: "displacement"
  # Non-rigid stiffness per level, stiff to soft (unit-height mesh, data
  # terms normalised to one point per vertex); affine deformation.
  stiffness_schedule: [100.0, 40.0, 15.0, 6.0, 3.0, 1.5, 0.7, 0.3]
  # The same for the displacement deformation (membrane term per edge divided
  # by the mean squared edge length; not comparable with the affine values).
  # Tuned on the synthetic photo sets: ending at 0.0004 instead of 0.0009
  # improved param_mae on all five (e.g. LAD 0.096 -> 0.075, sample
  # 0.045 -> 0.039); softer still helps LAD but fits the sample's noise
  # (calibration/README.md). A bending term did not help.
  displacement_stiffness_schedule: [0.3, 0.12, 0.045, 0.018, 0.009, 0.0045, 0.0021, 0.0009, 0.0004]
  # Correspondence + solve rounds per stiffness level.
  iterations_per_level: 4
  # Non-rigid step ignores points further than this fraction of the height.
  nonrigid_gate_fraction: 0.03
  # Non-rigid step keeps this fraction of the gated points.
  trim_fraction: 0.9
  # Smallest scale of the Cauchy kernel on point distances, fraction of the
  # height (the kernel is at least the median match distance).
  robust_scale_fraction: 0.005
  # Weight of all SfM points together.
  point_weight: 1.0
  # Weight of all triangulated 3D landmarks together ...
  landmark_weight: 1.0
  # ... and of all 2D landmark viewing rays together (reprojection term),
  # for exact landmarks ...
  ray_weight: 20.0
  # ... both scaled by the landmarks' trust exp(-(e / landmark_noise_px)^2),
  # e = the median distance of a 2D landmark to the projection of its
  # triangulated 3D landmark (observations seen in 2+ views, detector
  # failures beyond max_landmark_error_px left out). Exact landmarks of the
  # synthetic sets (0.15-0.44 px) keep 67-95 % of them; a detector's (dlib on
  # rendered heads: 2.0-3.2 px) under 0.03 %, since its bias, not the head,
  # would be built into C (calibration/README.md). 0 = off: as given.
  landmark_noise_px: 0.7
  # Weight of all silhouette rim rays together (the head's outline in every
  # photo with a mask from the landmarks stage); 0 = no silhouette term.
  silhouette_weight: 1.0
  # Which part of C's outline is matched: head (all of it; photos of a bald or
  # rendered head) | face (between the chin and the brows: real photos, where
  # hair and shoulders make the rest of the outline).
  silhouette_region: "head"
  # Rim points are matched to the mask's outline within this many pixels
  # along their projected normal ...
  silhouette_search_px: 60.0
  # ... and weighted by a Cauchy kernel of this scale (pixels). Wide, so that
  # what lies far outside O's outline pulls (the LAD head's pointed ears:
  # fitted_rmse_rel 2.4 % -> 1.4 %); 20 / 4 px before (calibration/README.md).
  silhouette_robust_px: 30.0
  # Weight of the reverse matches (each sample of a mask's outline pulls the
  # rim point nearest to it, across the rim) against the rim-to-outline ones;
  # 0 = none. They reach thin parts of the outline no rim normal meets (LAD's
  # ear tips: fitted_rmse_rel 1.44 -> 1.19 % on seed 6). Only with
  # silhouette_region head (calibration/README.md).
  silhouette_outline_weight: 2.0
  # A level that folds more than this fraction of faces is rejected.
  max_flipped_fraction: 0.002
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
  # Region weights: nu_i = importance_i x the weight of the region(s) vertex i
  # lies in (they MULTIPLY the importance, so importance 0 stays 0; with
  # use_importance: false they act alone; overlapping regions multiply; 1 =
  # no change, 0 = leave the region out of the loss). Regions come from the
  # model's 68 iBUG landmarks on the base mesh: jaw 1-17, brows 18-27, nose
  # 28-36, eyes 37-48, mouth 49-68 (vertices within region_radius of a
  # landmark of the group), back (behind the plane through landmarks 1 and
  # 17, facing forward). Unknown names are errors. E.g. --set
  # fit.region_weights.nose=3.0
  region_weights:
    jaw: 1.0
    brows: 1.0
    nose: 1.0
    eyes: 1.0
    mouth: 1.0
    back: 1.0
  # Full region weight within this fraction of the head height (extent along
  # the model's up axis) of a region's landmarks ...
  region_radius: 0.06
  # ... then a smooth fade to weight 1 over this further fraction (back: the
  # fade-in depth behind its plane).
  region_falloff: 0.04
  # Residual metric: C's vertices are placed across the surface by the data
  # but along it only near the landmarks, so after the Euclidean fit a second
  # pass (pose held) measures each residual's component along the surface
  # with this weight, rising to 1 within tangential_radius x head height of
  # a landmark (fitting/tangential_metric.h). 1 = the plain Euclidean loss.
  # 0.01 since C follows the outline and exact landmarks harder (mean
  # param_mae on nine synthetic sets 0.039 at 0.05, 0.037 at 0.01; six dlib
  # sets 0.126 / 0.125; fitting/README.md).
  tangential_weight: 0.01
  tangential_radius: 0.03
  # Landmark term: the model's landmark points (bound vertices, or a face's
  # vertices by their barycentric weights) get this multiple of the total
  # vertex weight, split evenly between the landmarks, on top of their own.
  # Calibration pins C best there (2D landmarks in every view); in between,
  # C's vertices may slide along the surface (fitting/README.md). 0 = off.
  # 30 since calibrate weighs exact landmark rays 20x (10 before; on nine
  # synthetic sets mean param_mae 0.050 at 10, 0.040 at 30, 0.042 at 50).
  landmark_share: 30.0
  # Each landmark's share is scaled by exp(-(e / landmark_reprojection_px)^2),
  # e = the larger of its multi-view reprojection error in pixels and the
  # median over all landmarks (reconstruct/landmarks3d.json): exact landmarks (~0.4 px) keep most of
  # it, detected ones (2-5 px) almost none, since the detector's bias would
  # be fitted instead of C's surface.
  landmark_reprojection_px: 1.0
  # Estimate rotation + translation of C jointly with alpha. On by default:
  # C comes from photos and is only placed in O's frame by a similarity.
  estimate_pose: true
  # With estimate_pose: also estimate a uniform scale (flags scale-like params).
  # On by default because a free-scale reconstruction cannot fix the size
  # (on the sample e2e case: param_mae 0.156 -> 0.122).
  estimate_scale: true
  # Outer iterations of ceres/irls (one linearisation + bounded inner solve each).
  max_iterations: 200
  # ceres/irls stop when the relative loss decrease falls below this ...
  function_tolerance: 1.0e-10
  # ... and the largest parameter change falls below this.
  parameter_tolerance: 1.0e-9
  # Floor of |r_i| in the IRLS weights, fraction of the bounding-box diagonal.
  # (1e-6 made the LAD fit with the landmark term at share 10 18x faster,
  # 3.4 -> 0.19 s, at the same result, but stopped a kinked test model at a
  # kink in the sanitizer build: kept at 1e-9. At share 30 that fit takes
  # 0.46 s with ceres, 0.08 s with irls; fitting/README.md.)
  irls_delta: 1.0e-9
  # gd: maximum number of iterations.
  gd_max_iterations: 20000
  # gd: stop when the relative loss decrease stays below this for 20 iterations.
  gd_function_tolerance: 1.0e-12
  # Black box: forward-difference step in alpha of the K+1 linearisation probes.
  blackbox_probe_step: 1.0e-3
  # Black box: IRLS iterations on the linearisation between real model calls.
  blackbox_inner_iterations: 30
  # Black box: maximum number of model evaluations (calls of the generator).
  blackbox_max_evaluations: 5000
  # Refinement: after the fit to C, calibrate's registration runs again from
  # the fitted model T(alpha) instead of O, onto the same photo data, and the
  # fit is repeated on that mesh (only in a workspace with a reconstruct
  # stage; writes fit/refined.obj and fit/refine.json). C itself stays
  # model-free: along the surface its vertices sit where O's were, where the
  # model's morphs (LAD's most) slide them. On 23 kept synthetic workspaces
  # mean param_mae 0.0344 -> 0.0275, fitted_rmse_rel 0.36 -> 0.19 %; LAD ring
  # fitted 1.29 -> 0.35 % (fitting/README.md). At most this many rounds
  # (0 = off) ...
  refine_rounds: 5
  # ... a next one only while the last moved T(alpha) by more than this
  # fraction of the head height (RMS over the vertices): the sample sets
  # mostly stop after one round (0.04-0.16 %), LAD's go on for 2-4 (0.16-0.6 %
  # in the first; its ear tips come closer each round). At 0.2 %: LAD ring
  # fitted 0.46 %; at 0.1 %: 0.27 %, but more sample sets take a second round
  # and the noise set drifts (0.033 -> 0.040).
  refine_tolerance: 0.0015
  # A round's registration runs the last this many levels of calibrate's
  # stiffness schedule (the template is already close) ...
  refine_levels: 4
  # ... with this many correspondence + solve rounds per level (calibrate's
  # other options apply as they are). Mean param_mae on nine kept sets, one
  # round: 0.0338 at 4 levels x 1, 0.0340 at 4 x 2, 0.0339 at 9 x 4 (5x the
  # time; LAD's fitted error lower).
  refine_iterations_per_level: 1
  # Rounds run only when calibrate trusts the landmarks at least this much
  # (exp(-(e / calibrate.landmark_noise_px)^2); exact ones 0.67-0.95). With
  # detected landmarks (trust < 0.03) one round was level at best (six dlib
  # sets: mean 0.125 -> 0.125 with all levels, 0.142 with four).
  refine_min_landmark_trust: 0.5
  # fit.landmark_share of the rounds' fits. Calibrate pins model-free C only
  # at the landmarks, so the first fit needs them at 30; the refinement's
  # mesh lies where the model puts its vertices along the whole surface, and
  # at 30 the landmarks' triangulation noise outweighs it (shipped photos'
  # fresh runs: head-length +0.33). Mean param_mae of 23 sets 0.0324 at 30,
  # 0.0283 at 10, 0.0277 at 5, 0.0276 at 3, 0.0378 at 0 (fitting/README.md).
  # 0 = no landmark term in the rounds (fit.landmark_share 0 leaves it on).
  refine_landmark_share: 5.0
  # A round's fit starts from the last round's alpha instead of the neutral
  # one (its phi weights and tangential metric stay the neutral alpha's, so it
  # minimises the same F). Black boxes pay for every step with a generator
  # call; false: every round starts from neutral, as the first fit does.
  refine_warm_start: true
  # Identifiability: |cosine| of weighted target columns above this is flagged.
  duplicate_cosine: 0.99
  # Identifiability: alpha closer than this to 0 or 1 is flagged at_bound.
  bound_tolerance: 1.0e-6
  # Identifiability: a standard deviation of alpha (from the fit's residual)
  # above this fraction of the range is flagged weak (not identifiable).
  weak_uncertainty: 0.1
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

# ---- synth (owned by render/; `headfit synth`, whose other settings are flags) ----
synth:
  # Skin of the synthetic head: auto (the model's own texture through its UVs
  # when it has one, i.e. LAD's head_color.tga over head_skingrain.tga; eyes,
  # brows, lips and hair stay procedural on top) | procedural (always the
  # procedural skin). The --texture flag overrides it.
  texture: "auto"
  # Textured skin: the colour under the texture layers. procedural (the
  # procedural skin pattern: blotches, pores, freckles, which give SIFT its
  # keypoints) | tone (one uniform skin colour, as LAD's viewer).
  texture_base: "procedural"
  # Textured skin: strength of the detail (grain) layer; the skin is
  # multiplied by 1 + strength * (grain - 1) in linear light, 1 = as LAD's
  # layer set, 0 = no grain. In [0, 4].
  texture_detail_strength: 1.0
# ---- end synth ----
