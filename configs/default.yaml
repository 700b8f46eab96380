# headfit's default configuration: every option of every stage with its default
# and its valid values. A file given with --config overrides these, --set
# stage.key=value overrides both; unknown keys and wrong types are errors.
# Written by `headfit options --yaml` from the options' declarations
# (XxxOptions::Schema()); edit those, not this file.

# The parametric head model (models/).
model:
  # LAD: apply Head Size as a bone scale about the mHead pivot (spec step 5).
  lad_head_size_bone_scale: false
  # LAD: expose the expression parameters (Express_*, Lipsync, Blink) for
  # fitting.
  lad_include_expressions: false
  # LAD: the avatar's sex, a fixed choice that is not fitted. (one of female,
  # male)
  lad_sex: "female"
  # Black-box models: seconds before one generator run is killed. (> 0)
  command_timeout_s: 60.0
  # A landmarks file that replaces the model's own binding (for example one
  # written by `headfit model landmarks`); empty: the model's own.
  landmarks: ""

# Reading and checking the photos (pipeline/stage_ingest.cc).
ingest:
  # Fewer readable photos than this is an error. (>= 1)
  min_images: 2
  # Larger photos (width x height) are refused before they are decoded. (>= 1)
  max_pixels: 100000000
  # Sensor width for EXIF focal lengths without focal-plane data or a 35 mm
  # equivalent (0: unknown, COLMAP estimates the focal length). (>= 0)
  sensor_width_mm: 0.0

# 68 iBUG landmarks and a head mask per photo (calibration/landmarks.h).
landmarks:
  # Where the 68 landmarks come from: an annotation beside a photo when present,
  # else dlib; always dlib; annotations required; or synth's truth.json. (one of
  # auto, dlib, file, truth)
  backend: "auto"
  # dlib's 68-point shape predictor (Debian libdlib-data).
  dlib_model: "/usr/share/dlib/shape_predictor_68_face_landmarks.dat"
  # Photos are scaled up for detection until the shorter side has this many
  # pixels: dlib's frontal detector misses faces under about 80 px. (>= 64)
  detect_min_side_px: 480
  # Photos are scaled down for detection above this shorter side (speed). (>=
  # 64)
  detect_max_side_px: 1200
  # dlib detector threshold adjustment: lower finds more, less certain faces.
  dlib_adjust_threshold: 0.0
  # Try OpenCV's profile cascade (and its mirror) when dlib finds no face.
  profile_fallback: true
  # The profile cascade (Debian opencv-data).
  profile_cascade: "/usr/share/opencv4/haarcascades/haarcascade_profileface.xml"
  # When no detector finds the face, predict its box from the neighbouring views
  # (in name order); it places the masks, the geometry decides the landmarks.
  neighbour_fallback: true
  # Fewer photos with landmarks than this is an error. (>= 0)
  min_images_with_face: 1
  # Radius of the overlay points, fraction of the face box. (in (0, 0.2))
  overlay_point_radius: 0.012
  # Write a head mask per photo (GrabCut seeded by the landmarks), for
  # calibrate's silhouette term.
  silhouette: true
  # The crop around the head is scaled down to this shorter side for the first
  # GrabCut. (in [32, 4096])
  silhouette_working_side_px: 120
  # GrabCut iterations at that size. (in [1, 20])
  silhouette_iterations: 2
  # Half width of the full-resolution band in which the outline is placed. (in
  # [1, 64])
  silhouette_band_px: 3

# COLMAP cameras and points, the landmarks guided by the geometry and
# triangulated, and the metric scale (calibration/reconstruction.h).
reconstruct:
  # Path or name (looked up on PATH) of COLMAP.
  colmap: "colmap"
  # COLMAP settings that register close-up face photos, or COLMAP's own
  # defaults. (one of face-capture, default)
  preset: "face-capture"
  # COLMAP camera model. (one of SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL,
  # OPENCV)
  camera_model: "SIMPLE_RADIAL"
  # One camera shared by all photos; auto: shared when every photo has the same
  # size, EXIF camera and focal length, and the other choice once when not every
  # photo registers. (one of auto, true, false)
  single_camera: "auto"
  # Known-rig mode when images.json gives every photo's intrinsics and pose.
  use_known_poses: true
  # Feature matching: exact nearest neighbours and OpenCV's RANSAC (the same
  # photos give the same reconstruction), or COLMAP's exhaustive matcher (not
  # repeatable run to run). (one of headfit, colmap)
  matcher: "headfit"
  # Restrict features to a dilated hull of the landmarks.
  use_masks: true
  # Mask growth beyond the landmark hull, fraction of the hull's size. (in [0,
  # 3])
  mask_dilation: 0.6
  # COLMAP SiftExtraction.max_image_size. (>= 100)
  max_image_size: 3200
  # COLMAP SiftExtraction.max_num_features. (>= 100)
  max_num_features: 8192
  # Threads of COLMAP and the matcher (-1: all cores). (>= -1)
  num_threads: -1
  # COLMAP --random_seed, for repeatable runs.
  random_seed: 0
  # Fewer registered photos than this is an error. (>= 2)
  min_registered: 3
  # With this many photos or fewer, points seen in only two are triangulated
  # too: a ring of 6 leaves the face with few points otherwise. 0 = never. (>=
  # 0)
  two_view_tracks_max_photos: 8
  # When the first model's landmarks reproject within this median, they are
  # added to COLMAP's database as tracks and the mapper runs again: face skin
  # gives few SIFT matches between views far apart. 0 = off. (>= 0)
  landmark_tracks_max_error_px: 1.0
  # After the first SfM, detect the landmarks again inside the face box the
  # triangulated landmarks predict, keep only points near their projection, and
  # triangulate again. Off: the detector's landmarks as found.
  guided_landmarks: true
  # A view's find disagrees with the geometry when its points' median distance
  # to the projections exceeds this fraction of the face's size. (> 0)
  guided_max_view_disagreement: 0.05
  # A point further than this fraction of the face's size from its projection is
  # dropped. (> 0)
  guided_max_point_disagreement: 0.03
  # Projected landmarks a view needs before a face box is predicted in it. (in
  # [3, 68])
  guided_min_projected: 20
  # A jaw point seen at more than this angle from its outward direction is
  # hidden behind the turned head (the outline points face sideways: about 90
  # from the front). (in (0, 180])
  guided_max_jaw_view_angle_deg: 100.0
  # Extra COLMAP feature_extractor options "Section.key=value"; they override
  # the preset and the options above.
  feature_extractor_args: []
  # ... of the matcher.
  matcher_args: []
  # ... of the mapper.
  mapper_args: []
  # Landmark triangulation: observations reprojecting further than this are
  # outliers. (> 0)
  landmark_max_reprojection_error_px: 8.0
  # Scale of the Cauchy loss of the landmarks' refinement, pixels. (> 0)
  landmark_robust_loss_px: 2.0
  # Landmarks less confident than this are not triangulated (a face box guessed
  # from the neighbouring views gives 0.25). (in [0, 1])
  landmark_min_confidence: 0.3
  # Inlier views a landmark needs. (>= 2)
  landmark_min_views: 2
  # The widest angle between a landmark's inlier rays must reach this: smaller
  # baselines give depth that is mostly noise. (in [0, 90))
  landmark_min_angle_deg: 2.0
  # Metric scale: from a rig's known poses, the interpupillary distance, a
  # printed ArUco marker, or none; auto = rig when every pose is known, else
  # free. (one of auto, rig, ipd, marker, free)
  scale: "auto"
  # Interpupillary distance for scale ipd, mm. (in (20, 120))
  ipd_mm: 63.0
  # Side of the printed marker for scale marker, mm. (> 0)
  marker_size_mm: 50.0
  # The marker's OpenCV ArUco dictionary.
  marker_dictionary: "DICT_4X4_50"

# O deformed onto the photos' points, landmarks and silhouettes: the calibrated
# model C (calibration/calibrate.h).
calibrate:
  # With a metric reconstruction, hold the similarity's scale at 1: the
  # non-rigid step then absorbs the head's real size.
  keep_metric_scale: true
  # Fewer triangulated landmarks bound on the model than this is an error. (>=
  # 3)
  min_landmarks: 6
  # With fewer SfM points near the head the point term is dropped and only the
  # stiffest level runs: landmarks alone cannot carry a soft deformation. (>= 0)
  min_points: 150
  # SfM points further than this fraction of the head height from the rigidly
  # aligned O are discarded (background, shoulders). (> 0)
  head_gate_fraction: 0.15
  # Weight of the jaw-contour landmarks (iBUG 1-17): on a turned head they
  # follow the silhouette, not fixed surface points. (>= 0)
  contour_landmark_weight: 0.3
  # 2D landmarks further than this from the rigidly aligned model's projection
  # are detector failures and ignored. (> 0)
  max_landmark_error_px: 40.0
  # C's placement in the model frame: the similarity that best maps O onto the
  # deformed mesh (C differs from O as little as possible), or the rigid
  # alignment found from the landmarks and ICP. (one of procrustes, data)
  frame: "procrustes"
  # Skip the non-rigid step (C = rigidly aligned O), for debugging.
  rigid_only: false
  # The landmarks' RANSAC similarity counts a landmark as an inlier within this
  # fraction of the landmarks' extent. (in (0, 1))
  landmark_inlier_fraction: 0.08
  # RANSAC samples of that similarity. (>= 1)
  ransac_iterations: 300
  # Iterations of the rigid point-to-plane ICP that refines the landmarks'
  # similarity with the SfM points. (>= 0)
  icp_iterations: 30
  # ICP ignores points further than this fraction of the head height from O. (>
  # 0)
  icp_gate_fraction: 0.06
  # ICP keeps this fraction of the gated pairs with the smallest distances. (in
  # (0, 1])
  icp_trim_fraction: 0.8
  # Weight of the 3D landmarks in ICP against all points together: they hold the
  # face where the point cloud is ambiguous. (>= 0)
  icp_landmark_weight: 0.5
  # A 3-vector per vertex after one global affine map, or a 4x3 map per vertex
  # (about 5x slower, no more accurate on the synthetic sets). (one of
  # displacement, affine)
  deformation: "displacement"
  # Stiffness per level of the affine deformation, stiff to soft. (each > 0)
  stiffness_schedule: [100.0, 40.0, 15.0, 6.0, 3.0, 1.5, 0.7, 0.3]
  # Stiffness per level of the displacement deformation (membrane term per mean
  # squared edge length, so independent of the mesh's resolution). (each > 0)
  displacement_stiffness_schedule: [0.3, 0.12, 0.045, 0.018, 0.009, 0.0045, 0.0021, 9.0e-04, 4.0e-04]
  # Correspondence and solve rounds per stiffness level. (>= 1)
  iterations_per_level: 4
  # Points further than this fraction of the head height from the current
  # surface are ignored (hair, background, the inside of the mouth). (> 0)
  nonrigid_gate_fraction: 0.03
  # Of the gated points, this fraction with the smallest distances is kept. (in
  # (0, 1])
  trim_fraction: 0.9
  # Smallest scale of the Cauchy kernel on point distances, fraction of the head
  # height. (> 0)
  robust_scale_fraction: 0.005
  # Weight of all SfM points together (1 = as much as one point per vertex). (>=
  # 0)
  point_weight: 1.0
  # Weight of all triangulated 3D landmarks together, same normalisation. (>= 0)
  landmark_weight: 1.0
  # Weight of all 2D landmark rays together: every view's landmarks pin C where
  # the points' depth is uncertain. (>= 0)
  ray_weight: 20.0
  # Weight of all silhouette rim rays together. (>= 0)
  silhouette_weight: 1.0
  # A level that flips more than this fraction of faces is rejected and the
  # previous level kept. (in [0, 1))
  max_flipped_fraction: 0.002
  # The landmark terms are weighted by the landmarks' trust exp(-(e / this)^2),
  # e = their median multi-view reprojection error: a detector's errors are
  # biased alike in every view and would be built into C. 0 = weights as given.
  # (>= 0)
  landmark_noise_px: 0.7
  # Which part of C's outline is matched to the photos' head masks: all of it (a
  # bald or rendered head), or between chin and brows (hair and shoulders make
  # the rest of a real photo's outline). (one of head, face)
  silhouette_region: "head"
  # Search range along the projected normal for the mask's outline, pixels. (>
  # 0)
  silhouette_search_px: 60.0
  # Scale of the Cauchy weight on the distance to the outline; wide, so that
  # parts far outside O's outline (pointed ears) still pull. (> 0)
  silhouette_robust_px: 30.0
  # Weight of the reverse matches, outline to rim (region head only): a thin
  # part of the outline C does not reach is found from its own side. (>= 0)
  silhouette_outline_weight: 2.0

# The parameters alpha minimising sum_i nu_i phi_i |C_i - T_i(alpha)|, and the
# refinement that repeats calibrate from T(alpha) (fitting/fit_options.h).
fit:
  # IRLS with bounded Ceres inner solves, IRLS with an active-set inner solve,
  # or projected gradient descent (the original method's baseline). (one of
  # ceres, irls, gd)
  solver: "ceres"
  # phi_i: 1 / (number of parameters moving vertex i), 1, or the inverse
  # Jacobian row norm (median 1). (one of count, none, jacobian)
  phi: "count"
  # A parameter moves a vertex when its full-range displacement exceeds this
  # fraction of the base mesh's bounding-box diagonal. (in [0, 1))
  phi_threshold: 1.0e-04
  # nu_i from the model's importance data; false: uniform.
  use_importance: true
  # Factors on nu_i per face region, from the model's 68 landmarks (jaw 1-17,
  # brows 18-27, nose 28-36, eyes 37-48, mouth 49-68; back: behind the plane
  # through 1 and 17). They multiply the importance; 0 leaves a region out. E.g.
  # --set fit.region_weights.nose=3.0 (names one of jaw, brows, nose, eyes,
  # mouth, back, each >= 0)
  region_weights:
    back: 1.0
    brows: 1.0
    eyes: 1.0
    jaw: 1.0
    mouth: 1.0
    nose: 1.0
  # Full region weight within this fraction of the head height of a region's
  # landmarks ... (in [0, 1))
  region_radius: 0.06
  # ... then a smooth fade to 1 over this further fraction. (in [0, 1))
  region_falloff: 0.04
  # Weight of a residual's component along the surface away from the landmarks
  # (a second pass after the Euclidean fit): C's vertices are placed across the
  # surface by the photos but along it only near the landmarks. 1 = the plain
  # Euclidean loss. (in [0, 1])
  tangential_weight: 0.01
  # Within this fraction of the head height of a landmark the along-surface
  # component counts fully. (in (0, 1))
  tangential_radius: 0.03
  # Weight of the model's landmark points, together, as a multiple of the total
  # vertex weight: calibration pins C best there. 0 = no landmark term. (in [0,
  # 1e6])
  landmark_share: 30.0
  # A landmark's share is scaled by exp(-(e / this)^2), e = the larger of its
  # multi-view reprojection error and the median: a detector's bias is not
  # fitted instead of C's surface. (> 0)
  landmark_reprojection_px: 1.0
  # Estimate C's rotation and translation with alpha: C is placed in O's frame
  # only by a similarity.
  estimate_pose: true
  # With estimate_pose, also a uniform scale: a reconstruction without a metric
  # scale cannot fix the size.
  estimate_scale: true
  # Outer iterations of ceres/irls (one linearisation and bounded solve each).
  # (>= 1)
  max_iterations: 200
  # ceres/irls stop when the relative loss decrease falls below this ... (>= 0)
  function_tolerance: 1.0e-10
  # ... and the largest parameter change below this. (>= 0)
  parameter_tolerance: 1.0e-09
  # Floor of |r_i| in the IRLS weights, fraction of the bounding-box diagonal;
  # larger floors are faster but stall at kinks of the loss. (in (0, 1))
  irls_delta: 1.0e-09
  # gd: iteration limit. (>= 1)
  gd_max_iterations: 20000
  # gd: stop when the relative decrease stays below this for 20 iterations. (>=
  # 0)
  gd_function_tolerance: 1.0e-12
  # Black box: forward-difference step in alpha of the K+1 probes. (in (0, 0.5])
  blackbox_probe_step: 0.001
  # Black box: IRLS iterations on the linearisation per real model call. (>= 1)
  blackbox_inner_iterations: 30
  # Black box: maximum number of generator calls. (>= 2)
  blackbox_max_evaluations: 5000
  # Identifiability: weighted target columns with |cosine| above this are
  # flagged near-duplicate. (in (0, 1])
  duplicate_cosine: 0.99
  # Identifiability: alpha this close to 0 or 1 is flagged at_bound. (in [0,
  # 0.5))
  bound_tolerance: 1.0e-06
  # Identifiability: a standard deviation of alpha above this fraction of the
  # range flags the parameter weak: its morph moves the vertices less than the
  # calibration error. (> 0)
  weak_uncertainty: 0.1
  # Refinement: calibrate's registration runs again from the fitted T(alpha)
  # instead of O and the fit is repeated, at most this many rounds (0 = off):
  # along the surface C's vertices sit where O's were, where the model's morphs
  # slide them. (in [0, 10])
  refine_rounds: 5
  # A next round runs only while the last moved T(alpha) by more than this
  # fraction of the head height (RMS). (>= 0)
  refine_tolerance: 0.0015
  # A round's registration runs the last this many levels of calibrate's
  # schedule (the template is already close) ... (>= 1)
  refine_levels: 4
  # ... with this many correspondence and solve rounds per level. (>= 1)
  refine_iterations_per_level: 1
  # Rounds run only when calibrate trusts the landmarks at least this much: they
  # pin the template's face in place. (in [0, 1])
  refine_min_landmark_trust: 0.5
  # fit.landmark_share of the rounds' fits: the refinement's mesh follows the
  # model along the whole surface, so the landmarks' noise would outweigh it at
  # the first fit's share. 0 = no landmark term in the rounds. (in [0, 1e6])
  refine_landmark_share: 5.0
  # A round's fit starts from the last round's alpha (black boxes pay for every
  # step with a generator call); false: from neutral.
  refine_warm_start: true
  # Uncertainty by resampling: the photo data are moved as if the head were the
  # model at this many other alphas near the fitted one, and calibrate, the fit
  # and its refinement run again on each; what they get wrong is each
  # parameter's uncertainty (fit/uncertainty.json). 0 = the residual-based
  # figure alone, which misses C's errors inside the model's span. (in [0, 100])
  uncertainty_samples: 6
  # The resampled alphas: the fitted alpha plus this times N(0, 1) per
  # parameter, clamped to [0, 1]: how far from the fit a face 'like this one'
  # may lie. A parameter the photos do not see comes out about this uncertain.
  # (in (0, 1])
  uncertainty_spread: 0.15
  # A resampled face whose median parameter error is above this (and 5x the
  # faces' typical one) is a failure of its own, counted apart and left out of
  # the parameters' spread. (> 0)
  uncertainty_gross_failure: 0.05
  # Seed of the resampled alphas' draws: the same photos give the same
  # uncertainties. (>= 0)
  uncertainty_seed: 1

# The HTML report (pipeline/stage_report.cc).
report:
  # Width in pixels of the report's images (photos are scaled down to it). (in
  # [64, 4096])
  image_width: 800
  # Views around the head for the residual heat maps. (in [1, 12])
  heatmap_views: 4
  # Residual (model units) drawn as full red; 0 = the 95th percentile. (>= 0)
  heatmap_max: 0.0

# `headfit synth`'s skin; its other settings are flags (render/appearance.h).
synth:
  # Skin of the synthetic head: the model's own texture through its UVs when it
  # has one (LAD), or always the procedural skin. The --texture flag overrides
  # it. (one of auto, procedural)
  texture: "auto"
  # Textured skin: the colour under the texture layers, the procedural pattern
  # (its blotches and pores give SIFT keypoints) or one uniform tone. (one of
  # procedural, tone)
  texture_base: "procedural"
  # Textured skin: strength of the grain layer; 1 = as the model's layer set, 0
  # = none. (in [0, 4])
  texture_detail_strength: 1.0
