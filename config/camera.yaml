# clot_ros virtual camera: every value the imaging model and the volume estimator assume.
# Sources and reasoning for each value: docs/camera.md ("Camera model", "Estimation") and the
# field comments of clot_ros/camera/config.py. The virtual_camera node declares each key as a
# parameter of the same name (with its range); ROS parameters override these defaults.
# Lengths in metres, times in seconds, signals in electrons (e) or digital numbers (DN).

camera:
  # --- timing
  frame_rate_hz: 10.0             # issue 4's minimum; 6000 volume samples per 10 min
  top_view_every: 4               # top camera 30 fps vs the Basler's 120 fps (paper III)
  # --- optics: pinhole, scaled orthographic projection at the catheter axis
  pixel_pitch_m: 5.5e-6           # KAI-01050-class CCD of the Basler avA1000-120k (datasheet)
  focal_length_m: 0.012           # 12 mm C-mount lens: object pixel = pitch * D / f = 80 um
  working_distance_m: 0.175       # lens to catheter axis; the lumen spans 50 rows
  width_px: 132                   # ROI: 10.6 mm of catheter, the clot plus 2.6 mm in front
  height_px: 72                   # ROI: 5.8 mm, the 5 mm catheter plus margin
  rear_margin_m: 0.5e-3           # ROI placed with the clot's rear face this far from its edge
  blur_sigma_px: 0.8              # Gaussian PSF: slightly defocused f/8 lens, wall curvature
  # --- illumination (back light)
  illumination_gradient_x: 0.2    # relative change across the ROI width (LED panel, +-10 %)
  illumination_gradient_v: 0.1    # across the ROI height
  exposure_fill: 0.75             # clear-fluid back light / full well: headroom for noise
  # --- sensor
  full_well_e: 20000.0            # interline CCD of this class (order of magnitude)
  read_noise_e: 12.0              # e rms, same source
  noise_scale: 1.0                # 1 = the sensor above, 0 = noise-free rendering
  bit_depth: 12                   # Mono12, published as mono16 MSB-aligned (8 gives mono8)
  # --- scene
  catheter_inner_radius_m: 0.002  # 4 mm inner diameter (INTERFACE.md, paper III)
  catheter_wall_thickness_m: 0.0005  # not in the paper: 5 mm outer diameter
  wall_attenuation_per_m: 200.0   # clear PVC/silicone: 55 % along the longest wall chord
  clot_attenuation_per_m: 300.0   # Beer-Lambert: 30 % through the 4 mm clot (translucent twin)
  clot_density_jitter: 0.003      # per-frame optical density noise (paper Fig. 7 "noise")
  robot_transmittance: 0.0        # NdFeB head, aluminium tail: opaque
  ray_samples: 50                 # samples per ray across the lumen (1 per pixel row)
  seed: 0                         # seed of the image noise

estimator:
  robot_optical_depth: 2.5        # tau above which a pixel is the opaque robot (8 % transmitted)
  robot_optical_depth_low: 1.8    # hysteresis: connected pixels above it are robot too
  clot_optical_depth: 0.06        # clot candidate threshold: 10x the per-pixel noise
  opening_px: 3                   # square structuring element of the opening (noise specks)
  closing_px: 0                   # closing off: pinholes change neither integral nor extents
  robot_margin_px: 2              # pixels around the robot its blurred edge hides (~3 sigma)
  rim_px: 2                       # rim around other components excluded with them
  calibration_frames: 10          # frames averaged to calibrate each clot
  calibration_volume_mm3: 0.0     # known initial volume; 0 = the first /clot/shape ("weighing")
  flat_field_frames: 16           # empty-catheter frames averaged into the flat field
  rate_window_s: 600.0            # Theil-Sen window: 18 % off at 300 s, 0.1 % at 600 s (bench)
  rate_min_samples: 50            # fewest samples in the window to publish a rate
  rate_min_span_s: 30.0           # growing window: first rate once samples span 30 s (sd ~0.1 mm3/min)
  rate_bins: 60                   # window reduced to this many bin medians before the fit
  rate_period_s: 1.0              # how often the rate is refitted and published
  method: optical_depth           # or silhouette (two-view disk integration, for comparison)
